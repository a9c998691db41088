"""Params files read without ROS (rig_common.params_file): the ROS arguments, node keys as rcl
matches them, what a node would ignore. Parameters in a node process:
tests/system/test_node_parameters.py; in this process: tests/graph/test_parameters.py."""
import pytest

from rig_common import nodes, params_file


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
        + ", ".join(nodes.KNOWN_NODES)]
    assert params_file.problems("rig.yaml", data, "aofc_node", "/", lambda name: True) == found[-1:]


def test_a_command_line_parameter_a_node_would_ignore_is_named():
    argv = ["--ros-args", "-p", "max_step:=2000", "--param", "J1:=0.02", "-p", "aofc_node:gamma_m:=1",
            "-p", "aofc:gamma_m:=1", "-r", "encoders:=/lab/enc", "--", "-p", "outside:=1"]
    overrides = params_file.command_line_parameters(argv)
    assert overrides == [("", "max_step"), ("", "J1"), ("aofc_node", "gamma_m"), ("aofc", "gamma_m")]
    plant = ("pendulum_node", "/", {"max_steps", "J1"}.__contains__)
    controller = ("aofc_node", "/", {"gamma_m"}.__contains__)
    assert params_file.command_line_problems(overrides, [plant, controller]) == [
        "command line: -p max_step:=... is not a parameter of pendulum_node or aofc_node (ignored)",
        "command line: -p aofc:gamma_m:=... names no node of this process (ignored); its nodes are pendulum_node, "
        "aofc_node"]
    # one node of the process declares J1, the one gamma_m is for declares it: nothing ignored
    strict = params_file.command_line_problems(overrides[:1], [plant], params_file.REFUSED)
    assert strict == ["command line: -p max_step:=... is not a parameter of pendulum_node (strict:=true)"]
    assert "ignored" not in strict[0]
