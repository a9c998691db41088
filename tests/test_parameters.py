"""Parameters as a user meets them: params files (misspelt and unknown keys, a node key that names
no node, a missing file, integers for floats), --help, the design rules across parameters, and the
log line of an accepted run-time change."""
import queue
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import yaml
from rclpy.parameter import Parameter

from conftest import run_process
from rig_common import params_file, schema
from rig_common.node_help import ROS_TYPE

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


# -- reading params files, without ROS
def test_params_files_are_taken_from_the_ros_arguments_only():
    argv = ["-h", "--ros-args", "-p", "a:=1", "--params-file", "one.yaml", "--", "--params-file", "x",
            "--ros-args", "--params-file", "two.yaml"]
    assert params_file.split_arguments(argv) == (["-h", "--params-file", "x"], ["one.yaml", "two.yaml"])


@pytest.mark.parametrize("key, applies", [
    ("pendulum_node", True), ("/pendulum_node", True), ("/**", True), ("/**/pendulum_node", True),
    ("/rig2/pendulum_node", False), ("/*", True), ("aofc_node", False), ("pendulum", False)])
def test_node_keys_match_as_rcl_matches_them(key, applies):
    assert bool(params_file.node_pattern(key).fullmatch("/pendulum_node")) == applies
    assert bool(params_file.node_pattern(key).fullmatch("/rig2/pendulum_node")) == (key not in (
        "pendulum_node", "/pendulum_node", "/*", "aofc_node", "pendulum"))


def test_what_a_node_would_ignore_is_named_with_its_file():
    data = {"pendulum_node": {"ros__parameters": {"Jl": 0.5, "J1": 0.02, "encoder": {"resolution": 1, "nois": 2}}},
            "/**": {"ros__parameters": {"mode": "lockstep", "mdoe": "x"}},
            "aofc_node": {"ros__parameters": {"J1": 1.0}},        # another node's section: not ours to judge
            "pendulum": {"ros__parameters": {"J1": 0.5}}}          # names no node of the rig
    declared = {"J1", "mode", "encoder.resolution"}
    found = params_file.problems("rig.yaml", data, "pendulum_node", "/", declared.__contains__)
    assert found == [
        "params file rig.yaml: 'Jl' under 'pendulum_node' is not a parameter of pendulum_node (ignored)",
        "params file rig.yaml: 'encoder.nois' under 'pendulum_node' is not a parameter of pendulum_node (ignored)",
        "params file rig.yaml: 'mdoe' under '/**' is not a parameter of pendulum_node (ignored)",
        "params file rig.yaml: node key 'pendulum' matches no rig node (ignored); the nodes are "
        + ", ".join(params_file.KNOWN_NODES)]
    assert params_file.problems("rig.yaml", data, "aofc_node", "/", lambda name: True) == found[-1:]


# -- node executables
@pytest.mark.process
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


@pytest.mark.process
def test_a_missing_params_file_is_one_line_naming_it(tmp_path):
    missing = tmp_path / "nowhere.yaml"
    out = run_process([str(BIN / "pendulum_node"), "--ros-args", "--params-file", str(missing)], 60)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.strip() == f"pendulum_node: error: params file {missing}: No such file or directory"


@pytest.mark.process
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


@pytest.mark.process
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


@pytest.mark.process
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


# -- in one process
def test_an_integer_is_a_float_parameter_s_value_from_a_file_and_at_run_time(ros, tmp_path, capfd):
    from aofc_controller.aofc_node import AofcNode
    from aofc_controller.params import ControllerParams

    path = write(tmp_path, {"aofc_node": {"ros__parameters": {"c_gain": 1, "k_pole": 30}}})
    node = AofcNode(cli_args=["--ros-args", "--params-file", str(path)])
    try:
        params = node.params(ControllerParams)
        assert (params.c_gain, params.k_pole) == (1.0, 30.0) and isinstance(params.c_gain, float)
        assert node.get_parameter("c_gain").type_ == Parameter.Type.DOUBLE
        assert node.set_parameters([Parameter("c_gain", value=2)])[0].successful
        assert node.get_parameter("c_gain").value == 2.0 and node.controller.params.c_gain == 2.0
        assert not node.set_parameters([Parameter("n_hidden", value=3.5)])[0].successful  # no float for an int
        assert not node.set_parameters([Parameter("use_nn", value=1)])[0].successful      # nor an int for a bool
    finally:
        node.destroy_node()


def test_design_rules_refuse_a_run_time_change_with_the_reason(ros):
    from aofc_controller.aofc_node import AofcNode

    node = AofcNode()
    try:
        for name, value, words in [("u_lim_hat", 0.05, "must exceed the amplifier's dead zone"),
                                   ("c_pole", 0.1786, "must be a lead compensator"),
                                   ("k_zero", 100.0, "not Hurwitz")]:
            result = node.set_parameters([Parameter(name, value=value)])[0]
            assert not result.successful and words in result.reason, (name, result.reason)
        assert node.controller.params.u_lim_hat == 1.2
        # a change the rules allow together: the dead zone taken smaller, then u_lim_hat below the old one
        assert node.set_parameters_atomically([Parameter("dead_zone_hat", value=0.01),
                                               Parameter("u_lim_hat", value=0.05)]).successful
    finally:
        node.destroy_node()


def test_each_accepted_run_time_change_is_one_info_line(ros, capfd):
    from reference_gen.reference_node import ReferenceNode

    node = ReferenceNode()
    try:
        capfd.readouterr()
        assert node.set_parameters([Parameter("amplitude", value=3.0)])[0].successful
        assert not node.set_parameters([Parameter("amplitude", value=1e6)])[0].successful  # refused: no line
        assert node.set_parameters_atomically([Parameter("shape", value="sine"),
                                               Parameter("diagnostics.stale_ms", value=50.0)]).successful
        logged = [line for line in capfd.readouterr().err.splitlines() if "parameter " in line]
        assert len(logged) == 3, logged
        assert "[INFO]" in logged[0] and logged[0].endswith("[reference_node]: parameter amplitude: 1.0 -> 3.0")
        assert {line.split("]: ")[-1] for line in logged[1:]} == {"parameter shape: 'square' -> 'sine'",
                                                                  "parameter diagnostics.stale_ms: 100.0 -> 50.0"}
    finally:
        node.destroy_node()
