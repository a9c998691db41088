"""The colcon workspace and the ament_python packages, as `ros2 run` on a full install uses them."""
import ast
import json
import os
import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from aofc_rig import configs
from conftest import REPO, run_process

PACKAGES = ("rig_common", "rig_bag", "pendulum_sim", "aofc_controller", "reference_gen", "rig_foxglove", "aofc_rig")


@pytest.mark.parametrize("package", PACKAGES)
def test_each_package_is_a_real_ament_python_package(package):
    root = REPO / "src" / package
    manifest = ET.parse(root / "package.xml").getroot()
    assert manifest.get("format") == "3"
    assert manifest.findtext("name") == package
    assert manifest.find("export/build_type").text == "ament_python"
    assert (root / "resource" / package).is_file()
    assert f"install_scripts=$base/lib/{package}" in (root / "setup.cfg").read_text()
    assert (root / package / "__init__.py").is_file()


@pytest.mark.process
def test_colcon_build_installs_a_runnable_executable(tmp_path):
    """Build a copy of ros_ws (which takes its packages from ../src) and run `rig` from
    install/aofc_rig/lib/aofc_rig/, with the environment of install/setup.bash."""
    shutil.copytree(REPO / "src", tmp_path / "src", ignore=shutil.ignore_patterns("*.egg-info", "__pycache__"))
    shutil.copytree(REPO / "ros_ws", tmp_path / "ros_ws", symlinks=True,
                    ignore=shutil.ignore_patterns("build", "install", "log"))
    ws = tmp_path / "ros_ws"
    colcon = Path(sys.executable).with_name("colcon")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("COLCON", "AMENT", "PYTHONPATH"))}
    build = run_process([str(colcon), "build", "--event-handlers", "console_cohesion-"], 300, cwd=ws, env=env)
    assert build.returncode == 0, build.stdout + build.stderr
    exe = ws / "install" / "aofc_rig" / "lib" / "aofc_rig" / "rig"
    assert exe.is_file() and os.access(exe, os.X_OK)
    script = (f"source {ws / 'install' / 'setup.bash'} && "
              f"{sys.executable} -c 'import aofc_rig, pendulum_sim; "
              "print(aofc_rig.__file__, pendulum_sim.__file__)' && "
              f"{exe} sim --headless --scenario proposed --duration 0.5 --json")
    run = run_process(["bash", "-c", script], 120, cwd=ws, env=env)
    assert run.returncode == 0, run.stderr
    where, report = run.stdout.strip().splitlines()
    assert all(path.startswith(str(ws / "install")) for path in where.split()), where
    assert json.loads(report)["finite"] is True
    # a node executable where `ros2 run pendulum_sim pendulum_node` finds it, and its config
    node = ws / "install" / "pendulum_sim" / "lib" / "pendulum_sim" / "pendulum_node"
    assert (ws / "install" / "pendulum_sim" / "share" / "pendulum_sim" / "config" / "pendulum.yaml").is_file()
    bad = run_process(["bash", "-c", f"source {ws / 'install' / 'setup.bash'} && {node} --ros-args -p J1:=-1.0"],
                      60, cwd=ws, env=env)
    assert bad.returncode == 2 and "J1" in bad.stderr, bad.stderr


@pytest.mark.process
def test_parameter_files_are_what_rig_config_writes(rig_exe):
    """The config/*.yaml files are generated from the parameter declarations (`rig config`)."""
    assert configs.stale(configs.source_root()) == []
    check = run_process([rig_exe, "config", "--check"], 120)
    assert check.returncode == 0, check.stderr


def test_a_stale_parameter_file_is_found(tmp_path):
    root = tmp_path / "src"
    for package, _, _, _ in configs.CONFIGS:
        shutil.copytree(REPO / "src" / package / "config", root / package / "config", dirs_exist_ok=True)
    shutil.copytree(REPO / "src" / "rig_foxglove" / "layouts", root / "rig_foxglove" / "layouts")
    path = root / "aofc_controller" / "config" / "aofc.yaml"
    path.write_text(path.read_text().replace("c_gain: 0.67", "c_gain: 0.7"))
    assert configs.stale(root) == [path]
    assert configs.write(root) == [path] and configs.stale(root) == []


STDLIB = set(sys.stdlib_module_names)
ROSDEP_KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml", "mcap": "python3-mcap",
               "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm", "control": "python3-control",
               "websockets": "python3-websockets", "foxglove": "python3-foxglove-sdk-pip",
               "distributed": "python3-distributed"}
"""The rosdep key of each third-party Python module the packages import (ROS packages are their own key)."""


def _imported(package: str) -> set[str]:
    names = set()
    for path in (REPO / "src" / package / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return {name for name in names if name not in STDLIB and name != package}


@pytest.mark.parametrize("package", PACKAGES)
def test_package_xml_declares_every_package_the_code_imports(package):
    manifest = ET.parse(REPO / "src" / package / "package.xml").getroot()
    declared = {e.text for e in manifest if e.tag in ("depend", "exec_depend")}
    needed = {ROSDEP_KEYS.get(name, name) for name in _imported(package)}
    assert needed <= declared, f"{package}/package.xml misses {sorted(needed - declared)}"


def test_the_plant_package_names_no_controller():
    """Φ of (37) is analysis (aofc_rig.analysis): the plant publishes physics only."""
    assert "aofc_controller" not in _imported("pendulum_sim")
    assert "aofc_controller" not in (REPO / "src" / "pendulum_sim" / "package.xml").read_text()


def test_readme_lists_the_topics_as_defined_in_code():
    from rig_common.topics import markdown_table

    assert markdown_table() in (REPO / "README.md").read_text()
