"""`rig sweep`: plant variations, the batched closed loop (the table `rig sweep` writes:
tests/system/test_sweep_cli.py)."""
from dataclasses import replace

import numpy as np
import pytest

from aofc_experiments import closed_loop, scenarios, sweep


def test_variations_are_a_pure_function_of_the_seed_and_stay_in_range():
    first, again, other = sweep.variations(50, 1), sweep.variations(50, 1), sweep.variations(50, 2)
    assert first == again and first != other
    r = sweep.Ranges()
    for v in first:
        assert all(r.inertia[0] <= j <= r.inertia[1] for j in (v.J1, v.J2, v.J3))
        assert r.stiffness[0] <= v.K <= r.stiffness[1] and r.friction[0] <= v.friction <= r.friction[1]
        assert r.dead_zone[0] <= v.dead_zone <= r.dead_zone[1] and r.u_lim[0] <= v.u_lim <= r.u_lim[1]
    s = first[0].scenario("proposed")
    assert s.plant.J2 == pytest.approx(scenarios.get("proposed").plant.J2 * first[0].J2)
    assert s.actuator.u_lim == first[0].u_lim and s.controller.u_lim_hat == 1.2  # the controller is not told


@pytest.mark.parametrize("scheme", sweep.SCHEMES)
def test_the_batched_loop_equals_the_scalar_one(scheme):
    batch = [v.scenario(scheme) for v in sweep.variations(3, 0)]
    together = closed_loop.run_batch(batch, 2.0)
    for scenario, traj in zip(batch, together, strict=True):
        alone = closed_loop.run(scenario, 2.0)
        worst = max(float(np.max(np.abs(alone[c] - traj[c]))) for c in closed_loop.COLUMNS)
        assert worst <= 1e-9, f"{scenario.name}: {worst}"


def test_the_batched_loop_refuses_what_it_does_not_model():
    with pytest.raises(ValueError, match="memory"):
        closed_loop.run_batch([scenarios.get("proposed"), scenarios.get("backlash")], 0.1)
    with pytest.raises(ValueError, match="ideal encoder"):
        closed_loop.run_batch([scenarios.get("proposed"), scenarios.get("sensor_noise")], 0.1)


def test_scenarios_with_different_controllers_and_references_batch_as_if_alone():
    """The study's batch: every Section V scenario but the nominal one, under two readings of
    the open choices (d, slope, Q, N̂(0), Tustin) and one of departures (Γ, k, the observer's poles,
    the NN's size, its teaching signal and leak), equal copy by copy to the scalar loop."""
    other = dict(delay_samples=3, sigmoid_slope=2.5, lyapunov_q1=0.1, lyapunov_q3=30.0, init_weight_scale=1.5,
                 discretization="tustin")
    departed = dict(gamma_m=3.0, gamma_n=0.2, sigma_mod=5.0, observer_pole_re=-164.24, observer_pole_im=164.24,
                    n_hidden=7, teaching="input", modification="e")  # n_hidden: a batch of its own
    batch = [replace(s, controller=replace(s.controller, **changes))
             for s in map(scenarios.get, scenarios.PAPER[1:]) for changes in ({}, other, departed)]
    for scenario, traj in zip(batch, closed_loop.run_batch(batch, 1.5), strict=True):
        alone = closed_loop.run(scenario, 1.5)
        worst = max(float(np.max(np.abs(alone[c] - traj[c]))) for c in closed_loop.COLUMNS)
        assert worst <= 1e-9, f"{scenario.name} {scenario.controller}: {worst}"


def test_a_batch_reports_its_progress_in_its_own_steps():
    """Progress counted in simulated steps: every ADVANCE_EVERY steps of each group of a batch (a
    group per NN shape), the rest at its end, batch_steps in all."""
    plain = scenarios.get("proposed")
    batch = [plain, replace(plain, controller=replace(plain.controller, n_hidden=7)), plain]  # two groups
    advanced: list[int] = []
    closed_loop.run_batch(batch, 0.45, advance=advanced.append)
    assert closed_loop.batch_steps(batch, 0.45) == 2 * 450 == sum(advanced)
    assert advanced == [closed_loop.ADVANCE_EVERY, closed_loop.ADVANCE_EVERY, 50] * 2


def test_a_local_sweep_counts_the_steps_its_processes_have_done():
    """The bar of `rig sweep` and `rig study` on local processes: the steps the pool's processes
    report (tasks.advance), so that it moves within a task, and ends at the jobs' steps in all."""
    from aofc_experiments import tasks

    jobs = [(scheme, sweep.variations(2, 0), 0.3) for scheme in sweep.SCHEMES]
    total = sum(closed_loop.batch_steps([v.scenario(s) for v in b], d) for s, b, d in jobs)
    seen: list[int] = []
    rows = tasks.Local(2).map(sweep._run_batch, jobs, "test", total, progress=seen.append)
    assert len(rows) == 2 and seen[-1] == total == 2 * 300 and seen == sorted(seen)


def test_a_sweep_runs_a_hosted_controller_on_each_drawn_rig_as_a_scheme_of_its_name():
    from aofc_experiments import closed_loop, metrics

    rows = sweep.run(2, seed=3, duration=8.0, workers=1, controllers=("pid",))
    assert [(r["index"], r["scheme"]) for r in rows] == [(i, s) for i in range(2) for s in ("baseline", "proposed",
                                                                                             "pid")]
    pid = rows[2]
    drawn = sweep.variations(2, 3)[0].scenario("pid")
    traj = closed_loop.run(drawn, 8.0)
    assert pid["ss_error"] == metrics.compute(traj, closed_loop.run(drawn.nominal_counterpart(), 8.0))["ss_error"]
    assert set(sweep.summary(rows)) == {"baseline", "proposed", "pid"}
    with pytest.raises(ValueError, match="no controller named"):
        sweep.run(2, duration=8.0, workers=1, controllers=("pdi",))
