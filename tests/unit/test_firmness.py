"""aofc_experiments.firmness: which runs' numbers depend on rounding."""
import math

from aofc_experiments import firmness, metrics, scenarios
from aofc_experiments.closed_loop import run


def _report(name: str, duration: float) -> dict:
    scenario = scenarios.get(name)
    return metrics.compute(run(scenario, duration), run(scenario.nominal_counterpart(), duration))


def test_a_converging_run_is_firm_and_a_diverging_one_is_not():
    """proposed settles: a 1e-12-rad nudge moves its metrics by about as much (3e-12 relative
    measured over 20 s). no_dc diverges: the same nudge moves them by O(1) (its rms_track spans
    1.64-2.15 rad over the nudges at 12 s, 1.44-7.08 at 20 s)."""
    settled = firmness.probe(scenarios.get("proposed"), _report("proposed", 6.0), 6.0)
    assert settled.firm and settled.spread == {}
    chaotic = firmness.probe(scenarios.get("no_dc"), _report("no_dc", 12.0), 12.0)
    assert not chaotic.firm
    assert set(chaotic.spread) == set(firmness.KEYS)
    low, high = chaotic.spread["rms_track"]
    assert math.isfinite(low) and high >= 1.2 * low


def test_the_nominal_loop_is_measured_against_itself():
    nominal = scenarios.get("nominal")
    traj = run(nominal, 3.0)
    assert firmness.probe(nominal, metrics.compute(traj, traj), 3.0).firm


def test_the_probe_reports_its_progress_in_its_runs_steps():
    """`rig paper`'s bar while a scenario's firmness is probed: every 200 steps of its nudged runs."""
    from aofc_experiments import closed_loop, firmness, metrics, scenarios

    scenario = scenarios.get("proposed")
    run, nominal = closed_loop.run(scenario, 0.45), closed_loop.run(scenario.nominal_counterpart(), 0.45)
    seen: list[int] = []
    found = firmness.probe(scenario, metrics.compute(run, nominal), 0.45, progress=seen.append)
    runs = 1 if found.firm else firmness.NUDGES
    assert seen == list(range(closed_loop.ADVANCE_EVERY, runs * 450 + 1, closed_loop.ADVANCE_EVERY))
