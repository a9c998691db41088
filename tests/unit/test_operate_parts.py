"""The operator commands' parts that need no graph: what a session expects and names as absent,
a `rig diag` row's level as its node stops and leaves, and every numeric flag's bound."""
import pytest
from diagnostic_msgs.msg import DiagnosticStatus

from aofc_rig.cli.arguments import OPERATOR_COMMANDS, operator_parser, parser
from aofc_rig.operate.params import STALE_S, Seen, diag_row, silent_row
from aofc_rig.operate.session import FORGET_S, GraphMemory


def test_a_session_expects_the_loop_where_a_node_of_ours_runs_and_names_what_is_absent():
    memory = GraphMemory()
    memory.update(["/rig2/pendulum_node", "/teleop"], now=0.0)
    assert memory.expected() == {"/teleop", "/rig2/pendulum_node", "/rig2/actuator_node", "/rig2/aofc_node",
                                 "/rig2/reference_node"}
    memory.update(["/rig2/pendulum_node"], now=12.0)
    assert memory.absent(["/rig2/pendulum_node"], now=12.0, waited_s=5.0) == [
        "missing: /rig2/actuator_node (a loop node of the rig, not discovered in 5 s)",
        "missing: /rig2/aofc_node (a loop node of the rig, not discovered in 5 s)",
        "missing: /rig2/reference_node (a loop node of the rig, not discovered in 5 s)",
        "gone: /teleop (left the graph 12 s ago)"]
    memory.update([], now=12.0 + FORGET_S + 1.0)
    assert memory.expected() == set()  # forgotten: nothing is expected of a graph that ended


def test_a_node_of_a_graph_of_ours_alone_expects_nothing_else():
    memory = GraphMemory()
    memory.update(["/teleop"], now=0.0)
    assert memory.absent(["/teleop"], now=1.0, waited_s=5.0) == []


def status(level: bytes) -> DiagnosticStatus:
    return DiagnosticStatus(level=level, name="aofc_node: controller", message="running")


def test_a_diag_row_is_stale_once_statuses_stop_and_gone_once_the_node_left():
    seen = Seen(status(DiagnosticStatus.OK), at=100.0)
    assert diag_row(seen, 100.5, in_graph=True)["level"] == "OK"
    stale = diag_row(seen, 100.0 + STALE_S + 1.0, in_graph=True)
    assert (stale["level"], stale["message"]) == ("STALE", "last status 4 s ago")
    assert diag_row(seen, 100.5, in_graph=False)["level"] == "GONE"
    assert silent_row("/aofc_node", in_graph=False, waited_s=5.0)["level"] == "MISSING"
    assert silent_row("/aofc_node", in_graph=True, waited_s=5.0)["message"] == "no status in 5 s"


@pytest.mark.parametrize("argv, flag", [
    (["sim", "--headless", "--duration", "1e9"], "--duration"),
    (["sim", "--duration", "nan"], "--duration"),
    (["bench", "--lockstep-duration", "inf"], "--lockstep-duration"),
    (["sweep", "--seed", "-1"], "--seed"),
    (["study", "--out", "x", "--budget", "0"], "--budget"),
    (["node", "list", "--timeout", "1e6"], "--timeout"),
    (["topic", "hz", "/encoders", "--window", "10000000"], "--window"),
    (["bag", "play", "x", "--wait-subscribers", "-1"], "--wait-subscribers"),
    (["daemon", "start", "--idle", "0"], "--idle"),
])
def test_every_numeric_flag_is_bounded_with_one_line(argv, flag, capsys):
    with pytest.raises(SystemExit) as stopped:
        parser().parse_args(argv)
    error = capsys.readouterr().err.strip()
    assert stopped.value.code == 2 and len(error.splitlines()) == 1 and f"argument {flag}" in error, error


def test_param_set_takes_name_value_pairs_in_order():
    args = operator_parser().parse_args(["param", "set", "aofc_node", "gamma_m", "0.6", "use_nn", "false"])
    assert list(args.pairs.items()) == [("gamma_m", "0.6"), ("use_nn", "false")]


@pytest.mark.parametrize("words, wrong", [(["gamma_m", "0.6", "use_nn"], "parameter 'use_nn' has no value"),
                                          (["gamma_m", "0.6", "gamma_m", "1"], "parameter 'gamma_m' is named twice")])
def test_param_set_refuses_an_odd_pair_with_one_line(words, wrong, capsys):
    with pytest.raises(SystemExit) as stopped:
        operator_parser().parse_args(["param", "set", "aofc_node", *words])
    error = capsys.readouterr().err.strip()
    assert stopped.value.code == 2 and len(error.splitlines()) == 1 and wrong in error, error


@pytest.mark.parametrize("argv", [["node", "list"], ["node", "info", "/aofc_node", "--timeout", "2"],
                                  ["param", "set", "aofc_node", "gamma_m", "3", "--no-daemon"],
                                  ["topic", "hz", "/encoders", "--window", "50"], ["diag", "--once", "--network"],
                                  ["daemon", "start", "--idle", "60"], ["topic", "list", "-t"]])
def test_the_operator_commands_parse_alike_without_the_scenarios(argv):
    assert argv[0] in OPERATOR_COMMANDS
    assert vars(operator_parser().parse_args(argv)) == vars(parser().parse_args(argv))


def test_an_operator_command_starts_without_numpy():
    """What a `rig node list` imports before it asks the daemon: no numpy, no models (0.28 -> 0.12 s
    for `import aofc_rig.cli.main` alone on the 2-core VM, 2026-12-18)."""
    import subprocess
    import sys

    code = ("import sys; from aofc_rig.cli import main; main.operator_parser().parse_args(['node', 'list']); "
            "print(sorted(m for m in ('numpy', 'aofc_experiments.scenarios', 'rclpy') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert done.stdout.strip() == "[]", done.stdout



def test_rig_param_set_takes_a_number_in_e_notation_for_a_double():
    """`rig param set NODE x 1e9`: YAML 1.1, which `ros2 param set` reads values with
    (rclpy.parameter.get_parameter_value), reads 1e9 as a string; for a DOUBLE it is that double."""
    from rcl_interfaces.msg import ParameterDescriptor, ParameterType

    from rig_common.param_client import parse_value

    double = ParameterDescriptor(type=ParameterType.PARAMETER_DOUBLE)
    assert (parse_value("1e9", double).type, parse_value("1e9", double).double_value) == (
        ParameterType.PARAMETER_DOUBLE, 1e9)
    assert parse_value("-2.5E-3", double).double_value == -2.5e-3 and parse_value("2", double).double_value == 2.0
    for text in ("nan", "fast"):  # no number: left a string, which the node refuses for a double
        assert parse_value(text, double).type == ParameterType.PARAMETER_STRING
    text = ParameterDescriptor(type=ParameterType.PARAMETER_STRING)
    assert parse_value("1e9", text).string_value == "1e9"  # a string parameter keeps its string


def test_a_diag_row_shows_the_amplifier_s_watchdog_trips_once_it_has_cleared():
    from diagnostic_msgs.msg import KeyValue

    values = [KeyValue(key="watchdog", value="ok"), KeyValue(key="watchdog_trips", value="2")]
    amplifier = DiagnosticStatus(level=DiagnosticStatus.OK, name="actuator_node: amplifier", message="running",
                                 values=values)
    assert diag_row(Seen(amplifier, at=100.0), 100.5, in_graph=True)["message"] == "running; watchdog trips 2"
    assert diag_row(Seen(status(DiagnosticStatus.OK), at=100.0), 100.5, in_graph=True)["message"] == "running"
