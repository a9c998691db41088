"""`rig controller new NAME DIR`: a small ament_python package with a controller of its own (a PD with
a dead-zone inverse, to be replaced), its entry point under ``rig.controllers``, a test that runs it
headless and in lockstep through the node graph, and a params file for the controller node."""
from __future__ import annotations

import keyword
import re
from pathlib import Path

FILES = {
    "package.xml": '''<?xml version="1.0"?>
<package format="3">
  <name>{name}</name>
  <version>0.0.1</version>
  <description>The controller {name} for the AOFC rig (rig sim --controller {name}).</description>
  <maintainer email="you@example.com">you</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rig_common</exec_depend>
  <exec_depend>rig_controllers</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
''',
    "setup.cfg": '''[develop]
script_dir=$base/lib/{name}
[install]
install_scripts=$base/lib/{name}
''',
    "setup.py": '''from setuptools import find_packages, setup

setup(
    name='{name}',
    version='0.0.1',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/{name}']),
        ('share/{name}', ['package.xml']),
        ('share/{name}/config', ['config/{name}.yaml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    description='The controller {name} for the AOFC rig',
    license='Apache-2.0',
    entry_points={{'rig.controllers': ['{name} = {name}.controller:{cls}']}},
)
''',
    "resource/{name}": "",
    "{name}/__init__.py": '"""The controller {name} for the AOFC rig (docs/controllers.md of the rig)."""\n',
    "{name}/controller.py": '''"""{cls}: u = K_p e - K_d dy/dt through a dead-zone inverse.
Replace it with your own law: keep the shape (Params, __init__ that may refuse, initial_state,
output, advance, INTERNALS)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from rig_common.schema import param, parameter_set
from rig_controllers.interface import HostedController, Output


@dataclass(frozen=True)
@parameter_set
class {cls}Params:
    """K_p and K_d placed on the rig's plant model K_n/(s(s + c)), K_n = 13.49, c = 0.18: closed-loop
    poles s^2 + 4.8 s + 9 (3 rad/s, damping 0.8), K_p = 9/K_n, K_d = (4.8 - c)/K_n."""

    dt: float = param(0.001, "control period", "s", ge=1e-5, le=1.0, read_only=True)
    kp: float = param(0.667, "proportional gain on e = y_d - y", "V/rad", ge=0.0)
    kd: float = param(0.342, "derivative gain on the measured y", "V s/rad", ge=0.0)
    dead_zone_hat: float = param(0.1, "the amplifier's dead zone as the inverse takes it", "V", ge=0.0)


class {cls}(HostedController):
    Params = {cls}Params
    INTERNALS = ("u_p", "u_d")

    def initial_state(self) -> float:
        return 0.0  # the previous y

    def output(self, state: float, y: float, y_d: float):
        p = self.params
        u_p, u_d = p.kp * (y_d - y), -p.kd * (y - state) / p.dt
        v = u_p + u_d
        u = v + math.copysign(p.dead_zone_hat, v) if v else 0.0
        return Output(u, (u_p, u_d)), y

    def advance(self, state: float, out: Output, update: float) -> float:
        return update
''',
    "test/test_{name}.py": '''"""{cls} headless and in lockstep through the rig's node graph: the same
numbers to the last bit."""
import numpy as np

from aofc_experiments import closed_loop, scenarios
from rig_controllers import registry


def test_{name}_is_registered():
    assert "{name}" in registry.names()


def test_{name}_runs_headless_and_in_lockstep_alike():
    from aofc_rig.graph import run as graph

    scenario = scenarios.with_controller(scenarios.get("proposed"), "{name}")
    headless, lockstep = closed_loop.run(scenario, 1.0), graph.run(scenario, "lockstep", 1.0).trajectory
    for column in ("y", "u", "g_u"):
        assert np.array_equal(headless[column], lockstep[column]), column
    assert np.ptp(headless["y"]) > 0.1
''',
    "config/{name}.yaml": '''# The controller node hosting {name}: aofc_node --ros-args --params-file config/{name}.yaml
aofc_node:
  ros__parameters:
    controller: {name}
    kp: 0.667
    kd: 0.342
    dead_zone_hat: 0.1
''',
}


def write(name: str, folder: Path) -> Path:
    """The package ``folder/name``; ValueError for a name that is no Python identifier in lower case or
    a folder that exists."""
    if not re.fullmatch(r"[a-z][a-z0-9_]*", name) or keyword.iskeyword(name):
        raise ValueError(f"controller new: NAME must be a lower-case Python identifier (a package name), got {name!r}")
    root = folder / name
    if root.exists():
        raise ValueError(f"controller new: {root} exists")
    cls = "".join(part.capitalize() for part in name.split("_"))
    for path, text in FILES.items():
        target = root / path.format(name=name)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text.format(name=name, cls=cls))
    return root
