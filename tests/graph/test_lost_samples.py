"""Faults in lockstep, the graph in this process: lost samples are resent and change nothing.
(A node process killed in a realtime run, a message lost for good: tests/system/test_faults.py.)"""
from rig_common import topics


def test_lost_samples_in_lockstep_are_resent_and_change_nothing():
    from aofc_experiments import closed_loop, scenarios
    from aofc_rig.graph import run as graph
    from pendulum_sim.link import LinkParams

    run = graph.run(scenarios.get("proposed"), "lockstep", 1.0, fault=graph.Fault("encoders", LinkParams(drop=0.005)))
    headless = closed_loop.run(scenarios.get("proposed"), 1.0)
    assert run.counts[topics.ENCODERS.name] > 1000  # some samples went twice
    assert max(float(abs(run.trajectory[c] - headless[c]).max()) for c in closed_loop.COLUMNS) == 0.0
