"""The node graph in lockstep and real time in this process, composed without launch (as `rig sim`
does). As processes: tests/system/test_graph_processes.py; its plan and records: tests/unit/test_graph_plan.py."""

import numpy as np
import pytest
from rclpy.parameter import Parameter

from aofc_experiments import closed_loop, metrics, scenarios
from aofc_rig.graph import composition, run as graph
from rig_common import handoff, runtime, topics
from support import assert_same_as_headless


@pytest.fixture(scope="module", params=["handoff on", "handoff off"])
def lockstep_in_process(request):
    """The 5-s lockstep run in one executor, with the in-process hand-off (rig_common.handoff) and
    without it."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(handoff.HANDOFF_ENV, request.param.split()[-1])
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


@pytest.mark.parametrize("changes", [
    {"nn_input_u": "now"},
    {"teaching": "correction", "gamma_m": 0.05, "gamma_n": 0.05, "modification": "e"},
    {"teaching": "input", "n_hidden": 7, "observer_pole_re": -164.24, "observer_pole_im": 164.24}])
def test_lockstep_with_other_structures_equals_the_headless_loop(changes):
    """nn_input_u "now" (the algebraic loop of (15), (22)-(23) solved each sample), and the
    departures of `rig study --space departures` (the teaching signal, the leak, the NN's size,
    the observer's poles) through the graph give the headless loop's run exactly, as the defaults do."""
    from dataclasses import replace

    scenario = scenarios.get("proposed")
    scenario = replace(scenario, controller=replace(scenario.controller, **changes))
    run, headless = graph.run(scenario, "lockstep", 1.0), closed_loop.run(scenario, 1.0)
    assert len(run.trajectory) == len(headless) == 1000
    assert all(np.array_equal(run.trajectory[c], headless[c]) for c in closed_loop.COLUMNS)


def test_a_paced_lockstep_run_takes_its_share_of_real_time_and_gives_the_same_run():
    """--real-time-factor: 1 s of simulated time at 4 x real time lasts at least 0.25 s of wall time
    minus one step, whatever the machine's speed (the pace holds each sample back to its time, it can
    only slow a run), and the run is the headless loop's, as at any pace."""
    run = graph.run(scenarios.get("proposed"), "lockstep", 1.0, real_time_factor=4.0)
    assert run.wall_s >= (1.0 - 0.001) / 4.0, run.wall_s
    assert_same_as_headless(run, 1.0)


def test_a_run_reports_its_progress_as_it_goes_counted_in_samples():
    """`rig paper`'s per-run bar: progress every PROGRESS_SAMPLES samples while the run goes, not
    once at its end (the EventsExecutor's timed spin returned only when the run was over)."""
    from aofc_rig.graph.composition import PROGRESS_SAMPLES

    calls = []
    run = graph.run(scenarios.get("proposed"), "lockstep", 1.0, progress=calls.append)
    assert run.samples == 1000
    # a resent sample counts again: the counts are the probe's arrivals, in steps of PROGRESS_SAMPLES
    assert calls[:3] == [PROGRESS_SAMPLES, 2 * PROGRESS_SAMPLES, 3 * PROGRESS_SAMPLES]


def test_lockstep_tracking_as_claimed(lockstep_in_process):
    report = metrics.compute(lockstep_in_process.trajectory,
                                        closed_loop.run(scenarios.get("nominal"), 5.0))
    assert report["finite"]
    assert report["rms_model"] < 0.1 and report["rms_vs_nominal"] < 0.1
    baseline = graph.run(scenarios.get("baseline"), "lockstep", 5.0).trajectory
    assert np.mean(np.abs(baseline["y_d"] - baseline["y"])[-500:]) > 3 * np.mean(
        np.abs(lockstep_in_process.trajectory["y_d"] - lockstep_in_process.trajectory["y"])[-500:])


@pytest.mark.realtime
def test_realtime_smoke_run_closes_the_loop():
    """The loop runs at the loop's priority and CPU, as a node process of its own would, its side
    thread just below on any CPU (while the plant samples, seen from the progress calls of the
    spinning thread); normal scheduling after."""
    import os
    import threading

    from aofc_rig.graph.layouts import LOOP_PRIORITY
    from rig_common import side

    def side_threads() -> set[tuple[int, int]]:
        found = set()
        for thread in threading.enumerate():
            if thread.name == side.THREAD_NAME and thread.is_alive():
                try:
                    found.add((os.sched_getscheduler(thread.native_id),
                               os.sched_getparam(thread.native_id).sched_priority))
                except OSError:  # it ended meanwhile
                    pass
        return found

    before, during, beside = (os.sched_getscheduler(0), os.sched_getaffinity(0)), [], set()

    def progress(samples: int) -> None:
        during.append((os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, os.sched_getaffinity(0)))
        beside.update(side_threads())
    run = graph.run(scenarios.get("proposed"), "realtime", 2.0, progress=progress)
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == before
    assert during and all(entry == (os.SCHED_FIFO, LOOP_PRIORITY, {max(before[1])}) for entry in during)
    assert beside == {(os.SCHED_FIFO, LOOP_PRIORITY - 1)} and side_threads() <= {(os.SCHED_OTHER, 0)}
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
        assert runtime.spin_until(executor, plant.finished, 10.0)
        # the sample went out before the amplifier left: how long the plant waited is its own
        # clock's business (tests/unit/test_lockstep.py), not a wall-clock bound taken from here
        assert "no applied voltage answered sample" in plant.error and "within 0.5 s" in plant.error
        assert plant.exit_code() == 1
    finally:
        for node in nodes[:2] + [plant]:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()


def test_the_executor_choice(monkeypatch):
    """EventsExecutor by default (docs/performance.md, "Executors"); the
    alternative still runs the graph to the same trajectory."""
    assert type(runtime.make_executor()).__name__ == "EventsExecutor"
    monkeypatch.setenv(runtime.EXECUTOR_ENV, "single")
    run = graph.run(scenarios.get("proposed"), "lockstep", 0.3)
    assert_same_as_headless(run, 0.3)
    monkeypatch.setenv(runtime.EXECUTOR_ENV, "bogus")
    with pytest.raises(ValueError, match=runtime.EXECUTOR_ENV):
        runtime.make_executor()


def test_a_run_of_processes_fails_only_once_its_samples_stop_coming():
    """composition.progressing, on a clock of its own: a slow run goes on as long as samples come
    (a bound of 10 x real time on the whole run failed four-process lockstep at a quarter speed)."""
    now, samples = [0.0], [0]
    going = composition.progressing(lambda: samples[0], lambda: now[0])
    first = composition.STARTUP_TIMEOUT_S + composition.STALL_TIMEOUT_S
    now[0] = first - 0.1
    assert going()  # start-up: the first sample may take STARTUP_TIMEOUT_S more
    for _ in range(100):  # one sample every half stall bound, for far longer than 10 x real time
        now[0] += composition.STALL_TIMEOUT_S / 2
        samples[0] += 1
        assert going()
    now[0] += composition.STALL_TIMEOUT_S + 0.1
    assert not going()  # none for the whole bound: stalled


def test_a_stalled_count_of_the_recorders_says_whether_the_recorder_still_reports(ros):
    """A realtime run of processes counts its samples from the recorder's statuses: a stall says
    whether those stopped too (the recorder is stuck, as rmw_fastrtps's message-lost deadlock left it)
    or still come (nothing new reaches the recorder)."""
    from aofc_rig.graph.record import STATUS_SILENCE_S, RecorderWatch

    watch = RecorderWatch()
    try:
        assert watch.stalled() == "the recorder, which counts them, still reports: nothing new reaches it"
        silent_s = STATUS_SILENCE_S + 7
        watch.heard_at -= silent_s
        assert watch.stalled() == f"the recorder, which counts them, has sent no status for {silent_s:.0f} s"
    finally:
        watch.destroy_node()
