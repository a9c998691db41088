"""Each node on its own, in this process: parameters, remapping, bad input, the amplifier watchdog
(the fixture ``harness``: support.Harness). A node executable's refusal to start:
tests/system/test_node_start_up.py.

Every wait is on an event (a message, a counter) with a generous deadline; nothing sleeps."""
import math
import time

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.parameter import Parameter

from rig_common import nodes, topics
from support import REPO, diagnostics_listener


def actuator(**params):
    from pendulum_sim.actuator_node import ActuatorNode

    return ActuatorNode(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


@pytest.mark.realtime
def test_watchdog_drops_to_zero_volts_and_recovers(harness):
    node = actuator(mode="realtime", timeout_ms=100.0)  # long enough that a loaded CI host does not trip it early
    h = harness(node)
    applied = h.listen(topics.APPLIED)
    statuses = []
    h.peer.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name,
                               lambda m: statuses.extend(m.status), topics.DIAGNOSTICS.qos)
    command = h.writer(topics.COMMAND)
    assert h.until(lambda: command.subscribers() >= 1 and node.count_subscribers(topics.APPLIED.name) >= 1)

    command.publish(time.time_ns(), [1.0])  # realtime stamps are wall time (the latency is taken from them)
    last_command = time.monotonic()  # when it was sent, not when its answer was seen (later on a loaded host)
    assert h.until(lambda: any(v == (0.9,) for _, v in applied))  # 1.0 V − 0.1 V dead zone
    assert h.until(lambda: applied[-1][1] == (0.0,)), "no 0 V after the commands stopped"
    assert time.monotonic() - last_command >= 0.100
    assert node.tripped
    assert h.until(lambda: any(s.level == DiagnosticStatus.ERROR for s in statuses))
    tripped = next(s for s in statuses if s.level == DiagnosticStatus.ERROR)
    assert {v.key: v.value for v in tripped.values}["watchdog"] == "tripped" and "watchdog" in tripped.message
    # counted once judged: when commands come back (or 1.5 s on, if the loop did not end upstream)

    stamp = time.time_ns()
    command.publish(stamp, [0.5])
    assert h.until(lambda: applied[-1] == (stamp, (0.4,))), "control did not resume"
    assert not node.tripped
    # published at once as it clears (its level also carries the timing of two commands 0.1 s apart,
    # and the first one's latency, which a loaded host takes past the 1-ms WARN threshold)
    assert h.until(lambda: {v.key: v.value for v in statuses[-1].values}["watchdog"] == "ok")
    assert "watchdog" not in statuses[-1].message
    assert {v.key: v.value for v in statuses[-1].values}["watchdog_trips"] == "1" and node.trips == 1
    assert node.summary().endswith("watchdog trips 1")

    # the loop ends upstream (no publisher of the commands left): that drop to 0 V is not a trip
    h.peer.destroy_publisher(command._pub)
    assert h.until(lambda: node.tripped)
    assert h.until(lambda: not node.trip_unreported), "the drop was not judged"
    assert node.trips == 1 and {v.key: v.value for v in statuses[-1].values}["watchdog_trips"] == "1"


def test_non_finite_commands_give_zero_volts_and_are_counted(harness):
    node = actuator(mode="lockstep")
    h = harness(node)
    applied = h.listen(topics.APPLIED)
    command = h.writer(topics.COMMAND)
    assert h.until(lambda: command.subscribers() >= 1 and node.count_subscribers(topics.APPLIED.name) >= 1)
    for ns, u in ((10, math.nan), (11, math.inf), (12, 0.6)):
        command.publish(ns, [u])
    assert h.until(lambda: len(applied) == 3)
    assert applied == [(10, (0.0,)), (11, (0.0,)), (12, (0.5,))]
    assert node.counts["non_finite"] == 2


def test_controller_rejects_malformed_samples_and_keeps_running(harness):
    from aofc_controller.aofc_node import AofcNode

    node = AofcNode(parameter_overrides=[Parameter("mode", value="lockstep")])
    h = harness(node)
    commands = h.listen(topics.COMMAND)
    wrong_names = h.writer(topics.ENCODERS, ("a", "b", "c"))
    too_short = h.writer(topics.ENCODERS, topics.DISKS[:2])
    samples = h.writer(topics.ENCODERS)
    reference = h.writer(topics.REFERENCE)
    assert h.until(lambda: samples.subscribers() >= 1 and reference.subscribers() >= 1
                   and node.count_subscribers(topics.COMMAND.name) >= 1)
    wrong_names.publish(0, [0.0, 0.0, 0.0])
    too_short.publish(0, [0.0, 0.0])
    assert h.until(lambda: node.counts["malformed"] == 2)
    samples.publish(0, [0.0, 0.0, 0.0])
    reference.publish(0, [1.0])
    assert h.until(lambda: len(commands) == 1)
    assert commands[0] == (0, (0.67,))  # u = u_lc = K1·e_d at the first sample
    assert node.counts["steps"] == 1


def test_lockstep_reference_runs_one_tick_ahead(harness):
    """Each /clock tick is answered with the next tick's y_d (the interval learnt from the ticks);
    a tick not sent ahead (the first, a resent one) with its own; a malformed tick is refused."""
    from rosgraph_msgs.msg import Clock

    from reference_gen.reference import ReferenceParams, reference
    from reference_gen.reference_node import ReferenceNode
    from rig_common.cdr import encode_clock

    node = ReferenceNode(parameter_overrides=[Parameter("mode", value="lockstep"), Parameter("start", value=0.0015)])
    h = harness(node)
    got = h.listen(topics.REFERENCE)
    clock = h.peer.create_publisher(Clock, topics.CLOCK.name, topics.CLOCK.qos)
    assert h.until(lambda: clock.get_subscription_count() >= 1)
    ms = 1_000_000
    for tick, expected in ((0, [0]), (ms, [ms, 2 * ms]), (ms, [ms]), (2 * ms, [3 * ms]), (b"\x00\x01", [])):
        before, rejected = len(got), node.counts["malformed"]
        clock.publish(encode_clock(tick) if isinstance(tick, int) else tick)
        wanted = before + len(expected)
        if expected:
            assert h.until(lambda n=wanted: len(got) >= n)
        else:
            assert h.until(lambda n=rejected: node.counts["malformed"] > n)
        assert [ns for ns, _ in got[before:]] == expected
    params = node.params(ReferenceParams)
    assert all(values == (reference(params, ns / 1e9),) for ns, values in got)
    assert {values[0] for _, values in got} == {0.0, 1.0}  # y_d(t) of each stamp's own time


def test_topics_are_remappable(ros):
    from aofc_controller.aofc_node import AofcNode

    node = AofcNode(cli_args=["--ros-args", "-r", "encoders:=/lab/encoders", "-r", "motor/command:=/lab/u"])
    try:
        subscribed = {s.topic_name for s in node.subscriptions}
        published = {p.topic_name for p in node.publishers}
        assert "/lab/encoders" in subscribed and "/reference" in subscribed
        assert "/lab/u" in published and "/controller/internals" in published
    finally:
        node.destroy_node()


def test_run_time_parameter_changes_are_validated(ros):
    from aofc_controller.aofc_node import AofcNode
    from pendulum_sim.pendulum_node import PendulumNode
    from reference_gen.reference import ReferenceParams
    from reference_gen.reference_node import ReferenceNode

    ref = ReferenceNode()
    controller = AofcNode()
    plant = PendulumNode(parameter_overrides=[Parameter("mode", value="lockstep")])
    try:
        assert not ref.set_parameters([Parameter("amplitude", value=1e6)])[0].successful  # out of range
        assert not ref.set_parameters([Parameter("shape", value="triangle")])[0].successful  # refused by the core
        assert ref.set_parameters([Parameter("amplitude", value=3.0)])[0].successful
        assert ref.params(ReferenceParams).amplitude == 3.0
        assert not controller.set_parameters([Parameter("k_zero", value=100.0)])[0].successful  # (27) unstable
        assert controller.set_parameters([Parameter("use_nn", value=False)])[0].successful
        assert not controller.controller.params.use_nn
        result = plant.set_parameters([Parameter("J1", value=0.02)])[0]
        assert not result.successful and "read-only" in result.reason
        descriptor = plant.describe_parameter("J1")
        assert descriptor.read_only and descriptor.floating_point_range[0].from_value == 0.0
        assert "inertia" in descriptor.description
    finally:
        for node in (ref, controller, plant):
            node.destroy_node()


@pytest.mark.parametrize("spec", [s for s in nodes.NODES if s.config is not None], ids=lambda s: s.name)
def test_config_files_list_every_declared_parameter_with_its_default(ros, spec):
    import importlib

    path = REPO / "src" / spec.package / "config" / spec.config
    module, _, cls = spec.node_class.partition(":")
    overrides = {"FoxgloveNode": {"port": 0}}.get(cls, {})  # a port of the system's choice, free for sure
    args = [a for k, v in overrides.items() for a in ("-p", f"{k}:={v}")]
    node = getattr(importlib.import_module(module), cls)(cli_args=["--ros-args", "--params-file", str(path), *args])
    try:
        names = [n for n in node.list_parameters([], 0).names
                 if n not in ("use_sim_time", "start_type_description_service")]
        declared = {p.name: p.value for p in node.get_parameters(names)}
        in_file = yaml.safe_load(path.read_text())[node.get_name()]["ros__parameters"]
        assert in_file == {**declared, **{k: in_file[k] for k in overrides}}
        for name in declared:
            assert node.describe_parameter(name).description, name
    finally:
        node.destroy_node()


def realtime_graph(**plant):
    from aofc_controller.aofc_node import AofcNode
    from pendulum_sim.pendulum_node import PendulumNode
    from reference_gen.reference_node import ReferenceNode

    realtime = [Parameter("mode", value="realtime")]
    return (ReferenceNode(parameter_overrides=realtime), AofcNode(parameter_overrides=realtime),
            actuator(mode="realtime"),
            PendulumNode(parameter_overrides=realtime + [Parameter(k, value=v) for k, v in plant.items()]))


def values(status) -> dict[str, str]:
    return {v.key: v.value for v in status.values}

TIMING_KEYS = {"samples", "deadline_misses", "rejected", "rate_hz", "window_s", "period_p50_us", "period_p99_us",
               "period_max_us", "latency_p50_us", "latency_p99_us", "latency_max_us", "deadline_miss_fraction",
               "input_age_ms", "level"}


@pytest.mark.realtime
def test_every_node_publishes_its_health(harness):
    nodes = realtime_graph()
    h = harness(*nodes)
    seen = diagnostics_listener(h)
    names = {"reference_node: reference", "aofc_node: controller", "actuator_node: amplifier",
             "pendulum_node: plant"}
    assert h.until(lambda: names <= set(seen) and all(int(values(seen[n][-1])["samples"]) > 0 for n in names),
                   timeout_s=15.0), sorted(seen)
    for name in names:
        status = seen[name][-1]
        assert TIMING_KEYS <= set(values(status)), name
        assert values(status)["level"] == {0: "OK", 1: "WARN", 2: "ERROR"}[status.level[0]]
        assert status.level == DiagnosticStatus.OK or status.message != "running"  # a level says why
    assert {"watchdog", "watchdog_trips"} <= set(values(seen["actuator_node: amplifier"][-1]))
    controller = values(seen["aofc_node: controller"][-1])
    assert {"nn_weight_norm_M", "nn_weight_norm_N", "model_error_rms_rad", "phi_tracking_error_rms"} <= set(controller)
    assert math.isfinite(float(controller["nn_weight_norm_N"])) and float(controller["nn_weight_norm_N"]) > 0
    assert float(values(seen["pendulum_node: plant"][-1])["latency_p50_us"]) > 0  # sample -> applied voltage


@pytest.mark.realtime
def test_when_the_plant_stops_controller_and_amplifier_report_stale_input(harness):
    nodes = realtime_graph(max_steps=300)
    plant = nodes[-1]
    h = harness(*nodes)
    seen = diagnostics_listener(h)
    assert h.until(lambda: plant.done.done(), timeout_s=15.0)

    def stale(name: str) -> bool:
        return any(s.level == DiagnosticStatus.ERROR and "stale input" in s.message for s in seen.get(name, []))
    assert h.until(lambda: stale("aofc_node: controller") and stale("actuator_node: amplifier"), timeout_s=10.0)
    amplifier = seen["actuator_node: amplifier"][-1]
    assert "watchdog tripped" in amplifier.message and values(amplifier)["watchdog"] == "tripped"


@pytest.mark.realtime
def test_the_plant_holds_a_silent_amplifier_s_voltage_only_until_its_timeout(harness):
    from pendulum_sim.pendulum_node import PendulumNode

    plant = PendulumNode(parameter_overrides=[Parameter("mode", value="realtime"),
                                              Parameter("start_subscribers", value=0)])
    h = harness(plant)
    seen = diagnostics_listener(h)
    applied = h.writer(topics.APPLIED)
    assert h.until(lambda: applied.subscribers() >= 1)
    assert h.until(lambda: plant.counts["samples"] > 0)
    applied.publish(time.time_ns(), [1.0])
    assert h.until(lambda: plant.counts["applied"] == 1)
    held_from = time.monotonic()
    assert h.until(lambda: any("0 V applied" in s.message for s in seen.get("pendulum_node: plant", [])))
    assert time.monotonic() - held_from >= 0.020
    status = seen["pendulum_node: plant"][-1]
    assert status.level == DiagnosticStatus.ERROR and values(status)["input"] == "timed out: 0 V applied"
    assert plant.rig.applied == 0.0
