"""The colcon workspace and the ament_python packages, as `ros2 run` on a full install uses them."""
import dataclasses
import json
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from aofc_controller.params import ControllerParams
from pendulum_sim.actuator import ActuatorParams
from pendulum_sim.encoder import EncoderParams
from pendulum_sim.plant import PendulumParams
from reference_gen.reference import ReferenceParams

from conftest import REPO

PACKAGES = ("rig_common", "rig_bag", "pendulum_sim", "aofc_controller", "reference_gen", "aofc_rig")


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


def test_colcon_build_installs_a_runnable_executable(tmp_path):
    """Build a copy of ros_ws (which takes its packages from ../src) and run `rig` from
    install/aofc_rig/lib/aofc_rig/, with the environment of install/setup.bash."""
    shutil.copytree(REPO / "src", tmp_path / "src", ignore=shutil.ignore_patterns("*.egg-info", "__pycache__"))
    shutil.copytree(REPO / "ros_ws", tmp_path / "ros_ws", symlinks=True,
                    ignore=shutil.ignore_patterns("build", "install", "log"))
    ws = tmp_path / "ros_ws"
    colcon = Path(sys.executable).with_name("colcon")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("COLCON", "AMENT", "PYTHONPATH"))}
    build = subprocess.run([str(colcon), "build", "--event-handlers", "console_cohesion-"], cwd=ws, env=env,
                           capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    exe = ws / "install" / "aofc_rig" / "lib" / "aofc_rig" / "rig"
    assert exe.is_file() and os.access(exe, os.X_OK)
    script = (f"source {ws / 'install' / 'setup.bash'} && "
              f"{sys.executable} -c 'import aofc_rig, pendulum_sim; print(aofc_rig.__file__, pendulum_sim.__file__)' && "
              f"{exe} sim --headless --scenario proposed --duration 0.5 --json")
    run = subprocess.run(["bash", "-c", script], cwd=ws, env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    where, report = run.stdout.strip().splitlines()
    assert all(path.startswith(str(ws / "install")) for path in where.split()), where
    assert json.loads(report)["finite"] is True
    # a node executable where `ros2 run pendulum_sim pendulum_node` finds it, and its config
    node = ws / "install" / "pendulum_sim" / "lib" / "pendulum_sim" / "pendulum_node"
    assert (ws / "install" / "pendulum_sim" / "share" / "pendulum_sim" / "config" / "pendulum.yaml").is_file()
    bad = subprocess.run(["bash", "-c", f"source {ws / 'install' / 'setup.bash'} && {node} --ros-args -p J1:=-1.0"],
                         cwd=ws, env=env, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "J1" in bad.stderr, bad.stderr


CONFIGS = [
    ("pendulum_sim/config/pendulum.yaml", "pendulum_node", [(PendulumParams(), ""), (EncoderParams(), "encoder.")]),
    ("pendulum_sim/config/actuator.yaml", "actuator_node", [(ActuatorParams(), "")]),
    ("aofc_controller/config/aofc.yaml", "aofc_node", [(ControllerParams(), "")]),
    ("reference_gen/config/reference.yaml", "reference_node", [(ReferenceParams(), "")]),
]


@pytest.mark.parametrize("path, node, sources", CONFIGS)
def test_parameter_files_hold_the_core_defaults(path, node, sources):
    values = yaml.safe_load((REPO / "src" / path).read_text())[node]["ros__parameters"]
    expected = {prefix + f.name: getattr(obj, f.name) for obj, prefix in sources for f in dataclasses.fields(obj)}
    assert {k: values[k] for k in expected} == expected
    assert all(type(values[k]) is type(v) for k, v in expected.items())


def test_readme_lists_the_topics_as_defined_in_code():
    from rig_common.topics import markdown_table

    assert markdown_table() in (REPO / "README.md").read_text()
