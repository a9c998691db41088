"""`rig topic`, `rig node`, `rig param` and `rig diag` against a running graph: the four node
executables started as a user starts them by hand (realtime, default parameters)."""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import domains
import pytest
import yaml

from aofc_rig.graph import record
from pendulum_sim.plant import PendulumParams
from rig_bag.recorder_node import LAST_STAMP
from rig_common import nodes
from support import Processes, assert_strictly_readable, end_daemons, run_process

LOOP = tuple(name for name in nodes.RIG_NODES if nodes.BY_NAME[name].in_loop)
BIN = Path(sys.executable).parent
RIG_TIMEOUT_S = 60.0
PERIOD_NS = round(PendulumParams().dt * 1e9)
"""Lockstep sample k is stamped k·PERIOD_NS."""
PER_SAMPLE = (*record.SAMPLED, *record.ANSWERED)
"""The loop topics with a message for every lockstep sample (twice for a resent one)."""


def rig(*args: str, env: dict | None = None):
    return run_process([str(BIN / "rig"), *args], RIG_TIMEOUT_S, env=env)


def start_graph(procs: Processes, logs: Path, env: dict | None = None, extra: dict | None = None,
                only: list[str] | None = None) -> None:
    """The loop's node executables (``only`` these), each logging to ``logs/<name>.log``."""
    for name in only or LOOP:
        args = [str(BIN / name), *(extra or {}).get(name, [])]
        procs.start(args, stdout=subprocess.DEVNULL, stderr=(logs / f"{name}.log").open("w"), env=env)


def wait_recorded(env: dict, last: dict[str, int], timeout_s: float = 30.0) -> dict[str, int]:
    """The recorder's latest stamp per topic ("last stamp <topic>" of its 1-Hz /diagnostics, in
    ``env``'s domain) once each reaches ``last`` [ns], or the latest ones seen after ``timeout_s``:
    a recorder drains its queue after the loop has ended, and stopping it before would cut the bag
    short. Stamps, not counts: a resent sample is recorded twice, so a count can reach the run's
    length while its last messages are still queued (each writer's arrive in order)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor

    stamps: dict[str, int] = {}

    def take(array: DiagnosticArray) -> None:
        for status in array.status:
            if "recorder" in status.name:
                stamps.update({kv.key.removeprefix(LAST_STAMP): int(kv.value) for kv in status.values
                               if kv.key.startswith(LAST_STAMP)})

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        node = rclpy.create_node("test_wait_recorded", context=context)
        node.create_subscription(DiagnosticArray, "/diagnostics", take, 10)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + timeout_s
        while any(stamps.get(t, -1) < ns for t, ns in last.items()) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    return {t: stamps.get(t, -1) for t in last}


def unlike_the_run(bag: Path, steps: int) -> dict[str, str]:
    """Per loop topic of a lockstep bag, how its stamps differ from the run's samples 0 ..
    steps - 1: each PER_SAMPLE topic must hold exactly those, and the reference at least those (it
    runs a tick ahead of the last). Empty: the bag holds every message of the run, from the first."""
    run = {k * PERIOD_NS for k in range(steps)}
    held = record.from_bag(bag).rows
    differs = {}
    for name in (*PER_SAMPLE, "reference"):
        stamps = set(held.get(name, {}))
        lacking, extra = sorted(run - stamps), sorted(stamps - run) if name in PER_SAMPLE else []
        if lacking or extra:
            differs[name] = (f"lacks {len(lacking)} of {steps}"
                             + (f", samples {lacking[0] // PERIOD_NS}..{lacking[-1] // PERIOD_NS}" if lacking else "")
                             + (f", and holds {len(extra)} not of the run" if extra else ""))
    return differs


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    """The loop running, its logs in a folder; the loop is closed (the plant receives voltages).
    The session's rig daemon goes first: it would name the nodes of earlier tests' runs as gone."""
    end_daemons(f"RIG_TEST_SESSION={os.environ['RIG_TEST_SESSION']}")
    logs = tmp_path_factory.mktemp("graph_logs")
    procs = Processes()
    try:
        start_graph(procs, logs)
        up = rig("topic", "echo", "/motor/applied", "--once", "--timeout", "30")
        assert up.returncode == 0, up.stderr
        yield logs
    finally:
        procs.end_all()


def test_topic_list_names_every_loop_topic_with_its_type(graph):
    done = rig("topic", "list", "-t", "--spin-time", "4")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    for topic in ("/encoders", "/reference", "/motor/command", "/motor/applied", "/diagnostics"):
        assert any(line.startswith(topic + " [") for line in lines), lines
    assert "/encoders [sensor_msgs/msg/JointState]" in lines


def test_topic_hz_prints_the_rate_as_ros2_does(graph):
    done = rig("topic", "hz", "/encoders", "--duration", "2.5")
    assert done.returncode == 0, done.stderr
    rates = [float(line.split(": ")[1]) for line in done.stdout.splitlines() if line.startswith("average rate: ")]
    assert rates and all(rate > 0 for rate in rates)
    assert any(line.startswith("\tmin: ") and " window: " in line for line in done.stdout.splitlines())


def test_topic_echo_once_and_one_field(graph):
    whole = rig("topic", "echo", "encoders", "--once")
    assert whole.returncode == 0, whole.stderr
    message = yaml.safe_load(whole.stdout.split("\n---")[0])
    assert message["name"] == ["disk1", "disk2", "disk3"] and len(message["position"]) == 3
    field = rig("topic", "echo", "/encoders", "--once", "--field", "position")
    assert field.returncode == 0, field.stderr
    assert len(yaml.safe_load(field.stdout.split("\n---")[0])) == 3


def test_topic_echo_refuses_a_bad_field_and_a_topic_nobody_publishes(graph):
    bad = rig("topic", "echo", "/encoders", "--once", "--field", "nope")
    assert bad.returncode == 1
    assert bad.stderr.strip().splitlines()[-1] == "rig topic: invalid field 'nope': JointState has no field 'nope'"
    missing = rig("topic", "echo", "/nobody", "--once", "--timeout", "1")
    assert missing.returncode == 1
    assert missing.stderr.strip().splitlines()[-1] == "rig topic: no publisher on /nobody (waited 1 s)"


def test_node_list_and_info(graph):
    listed = rig("node", "list", "--spin-time", "4")
    assert listed.returncode == 0, listed.stderr
    assert set(listed.stdout.split()) >= {"/" + name for name in LOOP}
    assert not any(name.startswith("/_") for name in listed.stdout.split())  # the terminal's own node is hidden
    info = rig("node", "info", "pendulum_node")
    assert info.returncode == 0, info.stderr
    lines = info.stdout.splitlines()
    assert lines[0] == "/pendulum_node"
    publishers, subscribers = lines.index("  Publishers:"), lines.index("  Subscribers:")
    assert "    /motor/applied: sensor_msgs/msg/JointState" in lines[subscribers:publishers]
    assert "    /encoders: sensor_msgs/msg/JointState" in lines[publishers:lines.index("  Service Servers:")]
    unknown = rig("node", "info", "/nobody", "--timeout", "1")
    assert unknown.returncode == 1 and "Unable to find node '/nobody'" in unknown.stderr


def test_param_set_get_and_refusals(graph):
    assert "  gamma_m" in rig("param", "list", "aofc_node").stdout.splitlines()
    done = rig("param", "set", "aofc_node", "gamma_m", "1")  # an integer for a float parameter
    assert (done.returncode, done.stdout.strip()) == (0, "Set parameter successful"), done.stderr
    got = rig("param", "get", "/aofc_node", "gamma_m")
    assert (got.returncode, got.stdout.strip()) == (0, "Double value is: 1.0")
    read_only = rig("param", "set", "aofc_node", "dt", "0.002")
    assert read_only.returncode == 1
    assert read_only.stderr.strip().splitlines()[-1].startswith("Setting parameter failed: ")
    out_of_range = rig("param", "set", "aofc_node", "gamma_m", "-1.0")
    assert out_of_range.returncode == 1 and "Setting parameter failed" in out_of_range.stderr
    assert rig("param", "get", "aofc_node", "gamma_m").stdout.strip() == "Double value is: 1.0"
    undeclared = rig("param", "get", "aofc_node", "nope")
    assert undeclared.returncode == 1 and "nope is not declared by aofc_node" in undeclared.stderr
    unset = rig("param", "set", "aofc_node", "nope", "1")
    assert unset.returncode == 1
    assert unset.stderr.strip().splitlines()[-1] == "Setting parameter failed: /aofc_node declares no parameter 'nope'"


def test_param_dump_writes_a_file_a_node_loads(graph, tmp_path):
    assert rig("param", "set", "aofc_node", "gamma_n", "0.25").returncode == 0
    dumped = tmp_path / "aofc.yaml"
    done = rig("param", "dump", "aofc_node", "--output", str(dumped))
    assert done.returncode == 0, done.stderr
    values = yaml.safe_load(dumped.read_text())["/aofc_node"]["ros__parameters"]
    assert values["gamma_n"] == 0.25 and values["mode"] == "realtime"
    # the same file loaded by a fresh controller, alone in a domain of its own
    env = {**os.environ, "ROS_DOMAIN_ID": domains.spare(0)}
    procs = Processes()
    try:
        procs.start([str(BIN / "aofc_node"), "--ros-args", "--params-file", str(dumped)],
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        got = rig("param", "get", "aofc_node", "gamma_n", "--timeout", "20", env=env)
        assert (got.returncode, got.stdout.strip()) == (0, "Double value is: 0.25"), got.stderr
    finally:
        procs.end_all()


def test_diag_once_tables_every_node(graph):
    done = rig("diag", "--once", "--spin-time", "8")  # Fast DDS re-announces participants every 3 s
    lines = done.stdout.splitlines()
    assert lines[0].split() == ["NODE", "LEVEL", "RATE_HZ", "LATENCY_P99_MS", "MISSES", "MESSAGE"]
    rows = {line.split(":")[0]: line for line in lines[1:]}
    assert set(rows) >= set(LOOP), lines
    levels = [line.split()[2] for line in lines[1:]]
    assert set(levels) <= {"OK", "WARN", "ERROR", "STALE"}
    assert done.returncode == (0 if set(levels) == {"OK"} else 1)


def test_usage_mistakes_exit_2_in_one_line():
    done = rig("param", "get", "aofc_node")
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1


def test_a_parameter_set_is_logged_recorded_and_replayed(tmp_path):
    """rig param set before the loop starts: the controller logs it, rig param get shows it, the
    bag records it, and replay-controller uses it (identical commands; the defaults differ)."""
    bag, steps = tmp_path / "bag", 2000
    env = {**os.environ, "ROS_DOMAIN_ID": domains.spare(1)}
    # every loop topic waits for the recorder by name (start_readers), as the by-hand recipe of docs/operating.md
    # says: a loop node that waited for a reader count alone let the bag miss the first commands
    # (seen: 1,922 of 2,000) or, a recorder still discovering the plant, the first samples (1,887)
    lockstep = ["--ros-args", "-p", "mode:=lockstep", "-p", "start_subscribers:=2",
                "-p", "start_readers:=recorder_node"]
    procs = Processes()
    try:
        recorder_log = tmp_path / "recorder.log"
        with open(recorder_log, "w") as out:  # its summary says what it drained and what DDS lost
            procs.start([str(BIN / "recorder_node"), "--ros-args", "-p", f"bag:={bag}", "-p", "use_sim_time:=true"],
                        stdout=out, stderr=subprocess.STDOUT, env=env)
        controller_log = tmp_path / "aofc_node.log"
        start_graph(procs, tmp_path, env, {name: lockstep for name in LOOP if name != "pendulum_node"},
                    only=[name for name in LOOP if name != "pendulum_node"])
        done = rig("param", "set", "aofc_node", "gamma_m", "1", "--timeout", "20", env=env)
        assert (done.returncode, done.stdout.strip()) == (0, "Set parameter successful"), done.stderr
        assert rig("param", "get", "aofc_node", "gamma_m", env=env).stdout.strip() == "Double value is: 1.0"
        plant = procs.start([str(BIN / "pendulum_node"), *lockstep, "-p", f"max_steps:={steps}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        assert plant.wait(timeout=120) == 0
        got = wait_recorded(env, {f"/{name}": (steps - 1) * PERIOD_NS for name in PER_SAMPLE})
    finally:
        procs.end_all()
    assert unlike_the_run(bag, steps) == {}, (got, recorder_log.read_text()[-2000:])  # every message, from the first
    assert "parameter gamma_m: 0.5 -> 1.0" in controller_log.read_text()
    assert assert_strictly_readable(bag)["/parameter_events"] >= 1
    info = rig("bag", "info", str(bag), "--json")
    recorded = json.loads(info.stdout)["parameters"]["/aofc_node"]
    history = [recorded["initial"]["gamma_m"]] + [c["value"] for c in recorded["changes"] if c["name"] == "gamma_m"]
    # declared (0.5) then changed; or, had the recorder come up after the declaration, found by its
    # snapshot (at 1.0 if taken after the change), the change itself recorded or not
    assert history[-1] == 1.0 and set(history) <= {0.5, 1.0}
    replayed = rig("bag", "replay-controller", str(bag))
    assert (replayed.returncode, replayed.stdout.strip()) == (0, f"identical: {steps} commands (parameters: bag)")
    defaults = tmp_path / "defaults.yaml"
    defaults.write_text("aofc_node:\n  ros__parameters:\n    gamma_m: 0.5\n")
    assert rig("bag", "replay-controller", str(bag), "--params", str(defaults)).returncode == 1
