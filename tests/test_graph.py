"""The node graph in lockstep and real time, composed without launch (as `rig sim` does)."""
import os
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter

from aofc_rig import closed_loop, composition, experiment, graph, scenarios
from aofc_rig.layouts import LAYOUTS
from conftest import assert_no_child_processes
from rig_common import runtime, topics

LOOP_TOPICS = (topics.ENCODERS.name, topics.COMMAND.name, topics.APPLIED.name)


def assert_same_as_headless(run: graph.GraphRun, duration: float):
    headless = closed_loop.run(scenarios.get("proposed"), duration)
    assert len(run.trajectory) == len(headless)
    worst = max(float(np.max(np.abs(run.trajectory[c] - headless[c]))) for c in closed_loop.COLUMNS)
    assert worst <= 1e-12, f"graph and headless differ by {worst}"
    return worst


@pytest.fixture(scope="module")
def lockstep_in_process():
    return graph.run(scenarios.get("proposed"), "lockstep", 5.0)


def test_lockstep_one_executor_equals_the_headless_loop(lockstep_in_process):
    run = lockstep_in_process
    print(f"\nlockstep, one executor: 5 s in {run.wall_s:.2f} s; max |graph - headless| = "
          f"{assert_same_as_headless(run, 5.0)}")
    # every topic once a sample (the reference one more: it runs a tick ahead), and again for a
    # sample the plant resent (none on a quiet host; a loaded one can hold a step past 0.2 s)
    for name, count in run.counts.items():
        assert run.stamps[name] == 5000 + (name == topics.REFERENCE.name), name
        assert count == run.stamps[name] + len(run.repeated.get(name, [])), name
    assert run.samples == 5000


def test_lockstep_tracking_as_claimed(lockstep_in_process):
    report = experiment.metrics.compute(lockstep_in_process.trajectory,
                                        closed_loop.run(scenarios.get("nominal"), 5.0))
    assert report["finite"]
    assert report["rms_model"] < 0.1 and report["rms_vs_nominal"] < 0.1
    baseline = graph.run(scenarios.get("baseline"), "lockstep", 5.0).trajectory
    assert np.mean(np.abs(baseline["y_d"] - baseline["y"])[-500:]) > 3 * np.mean(
        np.abs(lockstep_in_process.trajectory["y_d"] - lockstep_in_process.trajectory["y"])[-500:])


@pytest.mark.process
def test_lockstep_processes_equal_the_headless_loop():
    run = graph.run(scenarios.get("proposed"), "lockstep", 5.0, processes=True, layout=4)
    print(f"\nlockstep, four processes: 5 s in {run.wall_s:.2f} s; counts {run.counts}")
    assert_same_as_headless(run, 5.0)
    for name in LOOP_TOPICS:
        assert run.stamps[name] == 5000, name
        # a duplicate can only be a resend of an unanswered sample, at start-up discovery (every
        # 0.2 s until the last endpoints have matched): of the first samples, never mid-run
        assert run.counts[name] == 5000 + len(run.repeated.get(name, [])), name
        assert all(ns < 50 * 1_000_000 for ns in run.repeated.get(name, [])), (name, run.repeated[name][:5])
    assert_no_child_processes()


@pytest.mark.realtime
def test_realtime_smoke_run_closes_the_loop():
    run = graph.run(scenarios.get("proposed"), "realtime", 2.0)
    assert run.samples == 2000
    answered = len(run.trajectory)
    print(f"\nrealtime, one executor, 2 s: {run.counts}; {answered} samples answered")
    assert run.counts[topics.COMMAND.name] > 0 and answered > 0
    assert np.max(run.trajectory["y"]) > 0.3  # the disks moved toward y_d = 1 rad: the loop is closed
    assert np.all(np.isfinite(run.trajectory["u"]))


def test_a_lost_answer_is_a_clear_error_not_a_hang(ros):
    """Stop the actuator mid-run: the plant reports the unanswered sample after its timeout."""
    from aofc_controller.aofc_node import AofcNode
    from pendulum_sim.actuator_node import ActuatorNode
    from pendulum_sim.pendulum_node import PendulumNode
    from reference_gen.reference_node import ReferenceNode

    common = [Parameter("mode", value="lockstep"), Parameter("use_sim_time", value=True)]
    nodes = [ReferenceNode(parameter_overrides=common), AofcNode(parameter_overrides=common),
             ActuatorNode(parameter_overrides=common)]
    plant = PendulumNode(parameter_overrides=common + [Parameter("lockstep_timeout_s", value=0.5)])
    executor = runtime.make_executor()
    for node in nodes + [plant]:
        executor.add_node(node)
    try:
        assert runtime.spin_until(executor, lambda: plant.steps >= 100, 30.0)
        executor.remove_node(nodes[2])
        nodes[2].destroy_node()  # the amplifier goes away
        started = time.monotonic()
        assert runtime.spin_until(executor, plant.finished, 10.0)
        assert time.monotonic() - started >= 0.5
        assert "no applied voltage answered sample" in plant.error and plant.exit_code() == 1
    finally:
        for node in nodes[:2] + [plant]:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()


def test_the_graph_refuses_the_nominal_scenario():
    with pytest.raises(ValueError, match="headless"):
        graph.run(scenarios.get("nominal"), "lockstep", 1.0)


def test_the_executor_choice(monkeypatch):
    """EventsExecutor by default (README: 10x the SingleThreadedExecutor here); the
    alternative still runs the graph to the same trajectory."""
    assert type(runtime.make_executor()).__name__ == "EventsExecutor"
    monkeypatch.setenv(runtime.EXECUTOR_ENV, "single")
    run = graph.run(scenarios.get("proposed"), "lockstep", 0.3)
    assert_same_as_headless(run, 0.3)
    monkeypatch.setenv(runtime.EXECUTOR_ENV, "bogus")
    with pytest.raises(ValueError, match=runtime.EXECUTOR_ENV):
        runtime.make_executor()


def test_a_lockstep_record_missing_a_stamp_is_a_graph_error_not_a_key_error():
    """graph.trajectory on the probe's records of a two-sample lockstep run, one topic short."""
    from aofc_rig.probe import OBSERVED, Probe

    values = {topics.ENCODERS.name: (0.0, 0.0, 0.1), topics.REFERENCE.name: (1.0,), topics.COMMAND.name: (0.6,),
              topics.APPLIED.name: (0.5,), topics.INTERNALS_TOPIC.name: (0.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
              topics.GROUND_TRUTH_TOPIC.name: (0.0,) * 9}
    assert set(values) == {t.name for t in OBSERVED}
    full = Probe(rows={name: {0: v, 1_000_000: v} for name, v in values.items()})
    scenario = scenarios.get("proposed")
    assert len(graph.trajectory(scenario, full, lockstep=True)) == 2
    for name in values:
        short = Probe(rows={n: dict(rows) for n, rows in full.rows.items()})
        del short.rows[name][1_000_000]
        if name == topics.ENCODERS.name:
            assert len(graph.trajectory(scenario, short, lockstep=True)) == 1  # the plant sent one sample
            continue
        with pytest.raises(graph.GraphError, match="lockstep"):
            graph.trajectory(scenario, short, lockstep=True)
        assert len(graph.trajectory(scenario, short, lockstep=False)) == 1 + (name == topics.REFERENCE.name)


def test_a_layout_puts_the_loop_s_nodes_into_that_many_processes_the_plant_s_last():
    from aofc_rig.plan import GraphPlan
    from pendulum_sim.link import LinkParams
    from rig_common.node import SchedulingOptions

    proposed = scenarios.get("proposed")
    groups = {n: GraphPlan.make(proposed, "realtime", 1.0, processes=True, layout=n).process_groups()
              for n in (4, 2, 1)}
    assert groups[4] == [("recorder_node",), ("actuator_node",), ("aofc_node",), ("reference_node",),
                         ("pendulum_node",)]
    assert groups[2] == [("recorder_node",), ("aofc_node", "reference_node"), ("pendulum_node", "actuator_node")]
    assert groups[1] == [("recorder_node",), ("pendulum_node", "actuator_node", "aofc_node", "reference_node")]
    lockstep = GraphPlan.make(proposed, "lockstep", 1.0, processes=True, layout=2, with_reference=False,
                              fault=graph.Fault(topics.ENCODERS.name, LinkParams()))
    assert lockstep.process_groups() == [("fault_node",), ("aofc_node",), ("pendulum_node", "actuator_node")]
    # the recorder's process observes realtime process runs, at a real-time priority below the loop's
    realtime = GraphPlan.make(proposed, "realtime", 1.0, processes=True, layout=4)
    assert realtime.parameters["recorder_node"]["rt_priority"] == 40 < realtime.parameters["aofc_node"]["rt_priority"]
    assert all(realtime.parameters[n]["start_subscribers"] == 2 for n in ("pendulum_node", "aofc_node"))
    # a loop in one process runs on the last CPU unless told otherwise; in several, anywhere
    one = GraphPlan.make(proposed, "realtime", 1.0, processes=True)
    assert one.layout == 1 and one.parameters["pendulum_node"]["cpus"] == str(max(os.sched_getaffinity(0)))
    assert realtime.parameters["pendulum_node"]["cpus"] == ""
    told = SchedulingOptions(rt_priority=50, cpus="0-1")
    assert GraphPlan.make(proposed, "realtime", 1.0, processes=True, scheduling=told).parameters["aofc_node"]["cpus"] \
        == "0-1"
    with pytest.raises(ValueError, match="layout"):
        GraphPlan.make(proposed, "realtime", 1.0, processes=True, layout=3)


@pytest.mark.process
@pytest.mark.parametrize("layout", [2, 1])
def test_lockstep_in_fewer_processes_equals_the_headless_loop(layout):
    """rig_container composes them: each node its own, one executor a process."""
    run = graph.run(scenarios.get("proposed"), "lockstep", 2.0, processes=True, layout=layout)
    assert_same_as_headless(run, 2.0)
    assert {composition.label(g) for g in LAYOUTS[layout]} <= set(run.usage)
    assert_no_child_processes()


@pytest.mark.realtime
@pytest.mark.parametrize("layout", [1, 2])
def test_a_realtime_process_run_comes_from_the_recorder_s_complete_bag(layout):
    run = graph.run(scenarios.get("proposed"), "realtime", 2.0, processes=True, layout=layout)
    assert run.samples == 2000 and len(run.loop) == 2000  # counted from the loop's closing
    assert run.lost == {}  # graph.run raises otherwise
    # a row for every answered sample (and for one whose answer the plant had stopped for, the last)
    assert int(np.sum(run.loop.latency_us >= 0)) <= len(run.trajectory) <= 2000
    assert set(run.loop.answered) <= set(run.received[topics.COMMAND.name])
    assert "recorder_node" in run.usage and run.usage["rig"]["cpu_pct"] < 20  # no probe in this process
    assert_no_child_processes()


def test_a_record_is_checked_against_the_plant_s_record_of_its_loop():
    from aofc_rig import record
    from aofc_rig.probe import Probe
    from rig_common.health import LoopRecord

    loop = LoopRecord(np.array([10, 11, 12, 13]), np.array([-1.0, 400.0, -1.0, 700.0], dtype=np.float32))
    rows = {name: {ns: () for ns in (11, 12, 13)} for name in record.SAMPLED}
    rows.update({name: {ns: () for ns in (11, 13)} for name in record.ANSWERED})
    assert record.missing(Probe(rows=rows), loop) == {}  # sample 10 went out before the loop closed
    del rows[topics.COMMAND.name][13]
    del rows[topics.ENCODERS.name][12]
    lost = record.missing(Probe(rows=rows), loop)
    assert lost == {topics.ENCODERS.name: 1, topics.COMMAND.name: 1}
    assert record.describe(lost, loop, "the bag") == ("the run's record (the bag) is incomplete: it lacks 1 of 3 on "
                                                      "/encoders, 1 of 2 on /motor/command")
    assert record.last_stamps(loop)[topics.APPLIED.name] == 13


def test_a_nominal_loop_starts_where_the_run_s_first_sample_is():
    """A realtime plant starts after the reference has run a while: the nominal loop it is compared
    with starts from rest there, under the same reference."""
    nominal = scenarios.get("nominal")
    late = closed_loop.run(nominal, 2.0, start_s=3.5)
    assert late["t"][0] == 3.5 and late["y"][0] == 0.0
    assert np.array_equal(late["y_d"], closed_loop.run(nominal, 5.5)["y_d"][3500:])
    traj = closed_loop.run(scenarios.get("proposed"), 1.0)
    assert np.array_equal(experiment.nominal_for(traj)["y"], closed_loop.run(nominal, 1.0)["y"])
    # a realtime run's samples span more than their count when the plant missed ticks
    slipped = experiment.Trajectory(traj.scenario, {**traj.data, "t": traj["t"] * 1.1 + 3.5})
    spanned = experiment.nominal_for(slipped)
    assert spanned["t"][0] == 3.5 and spanned["t"][-1] == pytest.approx(slipped["t"][-1], abs=1e-3)
