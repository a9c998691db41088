"""The ament_python packages as files: package.xml, setup.cfg, resource/, the parameter files
and the dependencies the code imports (the colcon build and `rig config --check`:
tests/system/test_workspace.py)."""
import ast
import shutil
import sys
import xml.etree.ElementTree as ET

import pytest

from aofc_rig import configs
from rig_common import nodes
from support import REPO

PACKAGES = ("rig_common", "rig_bag", "pendulum_sim", "rig_controllers", "aofc_controller", "reference_gen",
            "aofc_experiments", "rig_foxglove", "aofc_rig")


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


def test_a_stale_parameter_file_is_found(tmp_path):
    root = tmp_path / "src"
    for package in {spec.package for spec in nodes.NODES if spec.config is not None}:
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
               "distributed": "python3-distributed", "pyarrow": "python3-pyarrow",
               "threadpoolctl": "python3-threadpoolctl", "playwright": "python3-playwright-pip"}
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
    """Φ of (37) is analysis (aofc_experiments.analysis): the plant publishes physics only."""
    assert "aofc_controller" not in _imported("pendulum_sim")
    assert "aofc_controller" not in (REPO / "src" / "pendulum_sim" / "package.xml").read_text()


def test_the_docs_list_the_topics_as_defined_in_code():
    from rig_common.topics import markdown_table

    assert markdown_table() in (REPO / "docs" / "operating.md").read_text()
