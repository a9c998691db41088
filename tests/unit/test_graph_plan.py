"""The node graph's run without running it: what a run is to do (its plan, its layouts), the
trajectory and the record from a probe's rows, the nominal loop a run is compared with.
The graph run: tests/graph/test_graph.py (in this process), tests/system/test_graph_processes.py."""
import os

import numpy as np
import pytest

from aofc_experiments import closed_loop, scenarios
from aofc_experiments.trajectory import Trajectory
from aofc_rig import sim
from aofc_rig.graph import run as graph
from rig_common import topics


def test_the_graph_refuses_the_nominal_scenario():
    with pytest.raises(ValueError, match="headless"):
        graph.run(scenarios.get("nominal"), "lockstep", 1.0)


def test_a_lockstep_record_missing_a_stamp_is_a_graph_error_not_a_key_error():
    """graph.trajectory on the probe's records of a two-sample lockstep run, one topic short."""
    from aofc_rig.graph.probe import OBSERVED, Probe

    values = {topics.ENCODERS.name: (0.0, 0.0, 0.1), topics.REFERENCE.name: (1.0,), topics.COMMAND.name: (0.6,),
              topics.APPLIED.name: (0.5,), topics.INTERNALS_TOPIC.name: (0.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
              topics.GROUND_TRUTH_TOPIC.name: (0.0,) * 9}
    assert set(values) == {t.name for t in OBSERVED}
    full = Probe(rows={name: {0: v, 1_000_000: v} for name, v in values.items()})
    scenario = scenarios.get("proposed")
    assert len(graph.trajectory(scenario, full.rows, lockstep=True)) == 2
    for name in values:
        short = Probe(rows={n: dict(rows) for n, rows in full.rows.items()})
        del short.rows[name][1_000_000]
        if name == topics.ENCODERS.name:
            assert len(graph.trajectory(scenario, short.rows, lockstep=True)) == 1  # the plant sent one sample
            continue
        with pytest.raises(graph.GraphError, match="lockstep"):
            graph.trajectory(scenario, short.rows, lockstep=True)
        assert len(graph.trajectory(scenario, short.rows, lockstep=False)) == 1 + (name == topics.REFERENCE.name)


def test_a_layout_puts_the_loop_s_nodes_into_that_many_processes_the_plant_s_last():
    from aofc_rig.graph.plan import GraphPlan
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


def test_a_record_is_checked_against_the_plant_s_record_of_its_loop():
    """record.missing on the stamps a record holds per topic (the recorder's bag streamed:
    tests/unit/test_run_record.py)."""
    from aofc_rig.graph import record
    from rig_common.health import LoopRecord

    loop = LoopRecord(np.array([10, 11, 12, 13]), np.array([-1.0, 400.0, -1.0, 700.0], dtype=np.float32))
    received = {name: np.array([11, 12, 13]) for name in record.SAMPLED}
    received.update({name: np.array([11, 13]) for name in record.ANSWERED})
    assert record.missing(received, loop) == {}  # sample 10 went out before the loop closed
    received[topics.COMMAND.name] = np.array([11])
    received[topics.ENCODERS.name] = np.array([11, 13])
    lost = record.missing(received, loop)
    assert lost == {topics.ENCODERS.name: 1, topics.COMMAND.name: 1}
    received[topics.APPLIED.name] = np.array([], dtype=np.int64)
    del received[topics.INTERNALS_TOPIC.name]
    assert record.missing(received, loop) == {**lost, topics.APPLIED.name: 2, topics.INTERNALS_TOPIC.name: 2}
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
    assert np.array_equal(sim.nominal_for(traj)["y"], closed_loop.run(nominal, 1.0)["y"])
    # a realtime run's samples span more than their count when the plant missed ticks
    slipped = Trajectory(traj.scenario, {**traj.data, "t": traj["t"] * 1.1 + 3.5})
    spanned = sim.nominal_for(slipped)
    assert spanned["t"][0] == 3.5 and spanned["t"][-1] == pytest.approx(slipped["t"][-1], abs=1e-3)


def test_a_realtime_run_that_fell_behind_says_so_in_one_line_with_its_figures():
    report = {"duration_s": 20.0, "realtime_samples": 20000, "realtime_span_s": 22.178, "realtime_missed_ticks": 2178,
              "realtime_on_time_fraction": 0.912, "realtime_deadline_misses": 1760, "realtime_watchdog_trips": 3}
    assert sim.fell_behind(report) == ("the loop fell behind real time: 20000 samples (20 s) took 22.2 s, 2178 "
                                       "missed ticks; 91.20% answered on time, 1760 deadline misses, 3 watchdog trips")
    kept_up = {**report, "realtime_missed_ticks": 100, "realtime_span_s": 20.1}  # 0.5%: the on-time target
    assert sim.fell_behind(kept_up) is None
    assert sim.fell_behind({"duration_s": 20.0, "ss_error": 0.03}) is None  # lockstep, headless: no clock to keep
