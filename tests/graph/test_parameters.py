"""Parameters of nodes in this process: integers for floats from a file and at run time, the design
rules across parameters, and the log line of an accepted run-time change. In the node
executables: tests/system/test_node_parameters.py; params files without ROS: tests/unit/test_params_file.py."""
from pathlib import Path

import yaml
from rclpy.parameter import Parameter


def write(tmp_path: Path, content: dict, name: str = "params.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(content))
    return path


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
        # a number spelt as a string, as `ros2 param set /aofc_node c_gain 3e0` sends it (YAML 1.1 reads a
        # float only with a dot): that double; words and nan stay refused
        assert node.set_parameters([Parameter("c_gain", value="3e0")])[0].successful
        assert node.get_parameter("c_gain").value == 3.0 and node.controller.params.c_gain == 3.0
        assert not node.set_parameters([Parameter("c_gain", value="nan")])[0].successful
        assert not node.set_parameters([Parameter("c_gain", value="big")])[0].successful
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
        before = " (before the first sample)"  # a set on the node's own thread, before it sampled
        assert "[INFO]" in logged[0]
        assert logged[0].endswith("[reference_node]: parameter amplitude: 1.0 -> 3.0" + before)
        assert {line.split("]: ")[-1] for line in logged[1:]} == {
            "parameter shape: 'square' -> 'sine'" + before, "parameter diagnostics.stale_ms: 100.0 -> 50.0" + before}
    finally:
        node.destroy_node()


def test_a_set_the_loop_does_not_take_in_time_is_refused_and_changes_nothing(ros):
    """A set through the parameter services (the side thread) to a node whose loop's thread does
    not come to a sample boundary: refused after HANDOVER_TIMEOUT_S, and never applied later."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from aofc_controller.aofc_node import AofcNode
    from rig_common.param_client import ParameterClient
    from rig_common.parameter_changes import HANDOVER_TIMEOUT_S

    controller, caller = AofcNode(), Node("_caller")
    executor = SingleThreadedExecutor()
    executor.add_node(caller)  # the controller's own executor is never spun: its loop never takes
    try:
        client = ParameterClient(caller, executor, "/aofc_node", timeout_s=5 * HANDOVER_TIMEOUT_S)
        client.wait()
        [result] = client.set_values({"gamma_m": 0.75})
        assert not result.successful and "did not take the change" in result.reason, result
        assert "nothing changed" in result.reason
        assert controller.get_parameter("gamma_m").value == 0.5 and controller.controller.params.gamma_m == 0.5
        controller.sample_starts(0)  # the loop comes to a boundary at last: the withdrawn change stays out
        assert controller.controller.params.gamma_m == 0.5 and controller.last_change == ""
    finally:
        executor.shutdown()
        caller.destroy_node()
        controller.destroy_node()
