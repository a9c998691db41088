"""Parameters as a user meets them in the node executables: params files (misspelt and unknown
keys, a node key that names no node, a missing file, integers for floats), --help and the design
rules at the start. Without ROS: tests/unit/test_params_file.py; run-time changes in this
process: tests/graph/test_parameters.py."""
import queue
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import yaml

from rig_common import schema
from rig_common.node_help import ROS_TYPE
from support import run_process

BIN = Path(sys.executable).parent

EXECUTABLES = {"pendulum_node": "pendulum_sim.pendulum_node.PendulumNode",
               "actuator_node": "pendulum_sim.actuator_node.ActuatorNode",
               "aofc_node": "aofc_controller.aofc_node.AofcNode",
               "reference_node": "reference_gen.reference_node.ReferenceNode",
               "recorder_node": "rig_bag.recorder_node.RecorderNode",
               "fault_node": "pendulum_sim.fault_node.FaultNode"}


def node_class(path: str):
    import importlib

    module, name = path.rsplit(".", 1)
    return getattr(importlib.import_module(module), name)


def write(tmp_path: Path, content: dict, name: str = "params.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(content))
    return path


@pytest.mark.parametrize("exe", sorted(EXECUTABLES))
def test_help_lists_every_parameter_without_starting_ros(exe):
    # the ROS arguments are invalid (rcl refuses `-p J1`): --help must not get as far as rclpy.init
    out = run_process([str(BIN / exe), "--help", "--ros-args", "-p", "J1"], 60)
    assert out.returncode == 0 and out.stderr == "", out.stderr
    assert out.stdout.startswith(f"usage: {exe} ")
    for group in node_class(EXECUTABLES[exe]).parameter_groups():
        default = group.cls()
        for name, spec in schema.fields(group.cls):
            kind = ROS_TYPE[type(getattr(default, name))]
            entry = next(line for line in out.stdout.splitlines() if line.startswith(f"  {group.prefix}{name} ("))
            assert f"({kind}) = " in entry and ("read-only" in entry) == spec.read_only, entry
            assert (f"[{spec.unit}]" in entry) == bool(spec.unit) and spec.bounds_text() in entry, entry
            assert f"      {spec.description}" in out.stdout
    assert run_process([str(BIN / exe), "-h"], 60).stdout == out.stdout


def test_a_missing_params_file_is_one_line_naming_it(tmp_path):
    missing = tmp_path / "nowhere.yaml"
    out = run_process([str(BIN / "pendulum_node"), "--ros-args", "--params-file", str(missing)], 60)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.strip() == f"pendulum_node: error: params file {missing}: No such file or directory"


@pytest.mark.parametrize("content, words", [
    ({"pendulum_node": {"ros__parameters": {"Jl": 0.02}}}, "'Jl' under 'pendulum_node' is not a parameter"),
    ({"pendulum": {"ros__parameters": {"J1": 0.02}}}, "node key 'pendulum' matches no rig node"),
])
def test_strict_refuses_what_the_node_would_ignore(tmp_path, content, words):
    path = write(tmp_path, content)
    out = run_process([str(BIN / "pendulum_node"), "--ros-args", "--params-file", str(path), "-p", "strict:=true"], 60)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1, out.stderr
    assert lines[0].startswith(f"pendulum_node: error: params file {path}: ") and words in lines[0]
    assert "(ignored)" not in lines[0] and "(strict:=true)" in lines[0]


def test_a_typo_in_a_command_line_parameter_is_a_warning_and_under_strict_an_error():
    typo = "command line: -p max_step:=... is not a parameter of pendulum_node"
    out = run_process([str(BIN / "pendulum_node"), "--ros-args", "-p", "max_step:=2000", "-p", "strict:=true"], 60)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and lines == [f"pendulum_node: error: {typo} (strict:=true)"], out.stderr
    # without strict: one warning, and the node runs on (here until its start-up times out, alone)
    out = run_process([str(BIN / "pendulum_node"), "--ros-args", "-p", "max_step:=2000",
                       "-p", "startup_timeout_s:=0.5"], 60)
    assert out.returncode == 1 and f"{typo} (ignored)" in out.stderr + out.stdout


@pytest.mark.parametrize("values, words", [
    ({"u_lim_hat": 0.05}, "u_lim_hat (0.05 V) of the hedge estimate g_hat(u) must exceed the amplifier's dead zone"),
    ({"c_pole": 0.1786}, "C(s) of (4) must be a lead compensator, c_zero (0.1786) below c_pole (0.1786)"),
    ({"k_zero": 100.0}, "Ā of (27) is not Hurwitz"),
])
def test_a_design_the_paper_rules_out_is_refused_at_start(tmp_path, values, words):
    path = write(tmp_path, {"aofc_node": {"ros__parameters": values}})
    out = run_process([str(BIN / "aofc_node"), "--ros-args", "--params-file", str(path)], 60)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and words in lines[0], out.stderr


class Lines:
    """The lines a process writes to a pipe, read by a thread, to wait on."""

    def __init__(self, pipe) -> None:
        self.seen: list[str] = []
        self._queue: queue.Queue[str] = queue.Queue()
        threading.Thread(target=lambda: [self._queue.put(line) for line in pipe], daemon=True).start()

    def wait_for(self, words: str, timeout_s: float = 60.0) -> str:
        """The first line with ``words``, seen before or within ``timeout_s``."""
        for line in self.seen:
            if words in line:
                return line
        while True:
            try:
                line = self._queue.get(timeout=timeout_s)
            except queue.Empty:
                raise AssertionError(f"no line with {words!r} within {timeout_s} s: {''.join(self.seen)}") from None
            self.seen.append(line)
            if words in line:
                return line


def test_unknown_keys_are_warnings_and_integers_are_taken_for_floats(processes, tmp_path):
    bag = tmp_path / "bag"
    path = write(tmp_path, {"recorder_node": {"ros__parameters": {"bag": str(bag), "flush_period_s": 1,
                                                                   "topic": "encoders"}},
                            "recorder": {"ros__parameters": {"bag": "elsewhere"}}})
    proc = processes.start([str(BIN / "recorder_node"), "--ros-args", "--params-file", str(path)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    lines = Lines(proc.stderr)
    misspelt = lines.wait_for("'topic'")
    assert "[WARN]" in misspelt and f"params file {path}: 'topic' under 'recorder_node' is not a parameter" in misspelt
    wrong_node = lines.wait_for("'recorder'")
    assert "[WARN]" in wrong_node and "node key 'recorder' matches no rig node" in wrong_node
    assert processes.end(proc) == 0, "".join(lines.seen)  # started with flush_period_s: 1, recorded
    assert (bag / "metadata.yaml").is_file()
