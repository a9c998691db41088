"""The shape of src/, read from the imports as text (nothing of the project is imported):
no import circles, and a ROS-free experiment core (aofc_experiments), as issue 22 set them."""
from __future__ import annotations

import ast
import subprocess
import sys
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src"
CORE = "aofc_experiments"
NOT_IN_CORE = ("rclpy", "rosidl_runtime_py", "rig_bag", "rig_foxglove", "aofc_rig")
"""What the core may not reach, directly or through other modules; nor any message package."""


def _is_message_package(name: str) -> bool:
    return name.endswith(("_msgs", "_interfaces"))


@lru_cache(maxsize=None)
def modules() -> dict[str, Path]:
    """Every module of src/'s packages by dotted name (a package by its __init__)."""
    found = {}
    for package_xml in sorted(SRC.glob("*/package.xml")):
        root = package_xml.parent
        for path in sorted(root.glob(f"{root.name}/**/*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def _package_of(name: str) -> str:
    return name if modules()[name].name == "__init__.py" else name.rpartition(".")[0]


@lru_cache(maxsize=None)
def imports(name: str) -> frozenset[str]:
    """What module ``name`` imports anywhere in it (a function's lazy import too): the project's
    modules by name, other packages by their top-level name."""
    found = set()
    for node in ast.walk(ast.parse(modules()[name].read_text())):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                package = _package_of(name).split(".")
                package = package[:len(package) - node.level + 1]
                base = ".".join(package + ([base] if base else []))
            targets = [f"{base}.{alias.name}" for alias in node.names] + [base]
        else:
            continue
        for target in targets:
            while target and target not in modules() and "." in target:
                target = target.rpartition(".")[0]
            if target in modules():
                if target != name and modules()[target].name != "__init__.py":
                    found.add(target)
            elif target:
                found.add(target.split(".")[0])
    return frozenset(found)


def _reach(name: str) -> set[str]:
    seen, todo = set(), [name]
    while todo:
        for target in imports(todo.pop()):
            if target not in seen:
                seen.add(target)
                if target in modules():
                    todo.append(target)
    return seen


def test_no_module_imports_a_module_that_imports_it_back():
    circles = sorted(name for name in modules() if name in _reach(name))
    assert circles == [], "modules in an import circle: " + ", ".join(circles)


def test_the_walk_sees_the_imports():
    """Guards the test above against a walk that finds nothing."""
    assert "aofc_experiments.trajectory" in imports("aofc_experiments.metrics")
    assert "aofc_rig.graph.composition" in _reach("aofc_rig.sim")
    assert "rclpy" in _reach("aofc_rig.sim")


def test_the_experiment_core_reaches_no_ros():
    for name in (m for m in modules() if m.split(".")[0] == CORE):
        bad = sorted(t for t in _reach(name) if t.split(".")[0] in NOT_IN_CORE or _is_message_package(t))
        assert bad == [], f"{name} reaches {bad}"


def test_the_experiment_core_depends_on_no_ros_package():
    depends = {e.text for e in ET.parse(SRC / CORE / "package.xml").getroot() if e.tag.endswith("depend")}
    assert not [d for d in depends if d in NOT_IN_CORE or _is_message_package(d)], depends


def test_importing_the_experiment_core_loads_no_ros():
    """What the static walk says, checked once in a fresh interpreter: every module of the core
    imported, and no rclpy or generated message module among what Python loaded."""
    names = [m for m in modules() if m.split(".")[0] == CORE]
    code = (f"import sys, {', '.join(names)}; "
            "sys.exit(','.join(sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py') "
            "or m.split('.')[0].endswith('_msgs'))) or None)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]


def test_aofc_rig_has_at_most_twelve_top_level_modules():
    top = [p for p in (SRC / "aofc_rig" / "aofc_rig").glob("*.py")]
    assert len(top) <= 12, sorted(p.name for p in top)
