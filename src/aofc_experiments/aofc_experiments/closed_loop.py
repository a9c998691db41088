"""Headless closed loop, in the step order the lockstep node graph uses.

Sample k (t_k = k·dt):
  1. the encoders sample the plant state x[k]     → y[k]
  2. the reference                                → y_d[k]
  3. the controller                               → u[k]
  4. the actuator                                 → g(u[k])
  5. the plant integrates one period, g(u[k]) held → x[k+1]
The true modelling error Φ[k] of (37) is computed from x[k], u[k] and g(u[k])
(analysis.modelling_error, as for the graph's runs; the controller never sees it).
"""
from __future__ import annotations

from typing import Callable

import numpy as np
from rig_controllers.interface import host_advance, host_output

from aofc_controller import controller as ctl
from aofc_controller.batch import SHARED, BatchController
from aofc_controller.design import plant_model
from pendulum_sim import actuator as act, encoder as enc, plant
from reference_gen.reference import reference
from rig_controllers import registry

from .analysis import modelling_error
from .scenarios import Change, Scenario, changed
from .trajectory import COLUMNS, Row, Trajectory, paper_columns, sample_time, steps_for

Observer = Callable[[ctl.ControllerState, ctl.ControllerOutput], None]
"""Called after each sample of a rig run with the controller's new state and its output: what
the trajectory does not keep (the NN weights, the teaching signal)."""


def run(scenario: Scenario, duration: float | None = None, observe: Observer | None = None,
        start_s: float = 0.0) -> Trajectory:
    """Simulate the scenario headless for ``duration`` [s] (default: the scenario's), from rest at
    the reference's time ``start_s`` [s] (a realtime run's nominal loop starts where its plant did)."""
    dt = scenario.controller.dt
    n = steps_for(scenario.duration if duration is None else duration, dt)
    if scenario.hosted is not None and not scenario.nominal:
        return Trajectory.from_rows(scenario, _run_hosted(scenario, n, start_s))
    controller = ctl.Controller(scenario.controller)
    rows = (_run_nominal(scenario, controller, n, start_s) if scenario.nominal
            else _run_rig(scenario, controller, n, observe, start_s))
    return Trajectory.from_rows(scenario, rows)


class _Schedule:
    """A scenario's changes, due by the stamp of the sample they take effect at."""

    def __init__(self, changes: tuple[Change, ...], dt: float, start_s: float) -> None:
        self._pending = sorted(changes, key=lambda c: c.at_ns)
        self._period_ns, self._start_ns = round(dt * 1e9), round(start_s * 1e9)

    def due(self, k: int) -> list[Change]:
        """The changes in force from sample ``k`` on that were not before it."""
        stamp = self._start_ns + k * self._period_ns
        due = [c for c in self._pending if c.at_ns <= stamp]
        self._pending = self._pending[len(due):]
        return due


def _run_rig(s: Scenario, controller: ctl.Controller, n: int, observe: Observer | None, start_s: float) -> list[Row]:
    pp, ap, ep, rp, cp = s.plant, s.actuator, s.encoder, s.reference, s.controller
    schedule = _Schedule(s.changes, cp.dt, start_s)
    _same_period(s, cp.dt)
    noise = ep.noise(n)
    ideal = ep.ideal
    measure, apply, step_plant, step_ctl = enc.measure, act.apply, plant.step, ctl.step
    x = plant.PendulumState()
    a_state = act.ActuatorState()
    c_state = controller.initial_state()
    rows = []
    append = rows.append
    for k in range(n):
        t = start_s + sample_time(k, cp.dt)
        due = schedule.due(k) if s.changes else ()
        if due:
            rp = changed(rp, [c for c in due if c.part == "reference"])
            if any(c.part == "controller" for c in due):  # the state carries over, as in the node
                cp = changed(cp, [c for c in due if c.part == "controller"])
                controller = ctl.Controller(cp)
        y = x.th3 if ideal else measure(ep, x.th3, noise[k, 2])
        y_d = reference(rp, t)
        c_state, out = step_ctl(controller, c_state, y, y_d)
        if observe is not None:
            observe(c_state, out)
        a_state, applied = apply(ap, a_state, out.u)
        g = applied.applied
        append(Row(t, y_d, y, out.y_m, out.u, g, out.u_lc, out.u_dc, out.u_nn, *out.e_hat,
                   modelling_error(pp, cp, x, g, out.u), x.th1, x.th2, x.th3))
        x = step_plant(pp, x, g)
    return rows


def _same_period(s: Scenario, dt: float) -> None:
    if abs(s.plant.dt - dt) > 1e-15 or abs(s.actuator.dt - dt) > 1e-15:
        raise ValueError(f"plant, actuator and controller periods differ: {s.plant.dt}, {s.actuator.dt}, {dt}")


def _run_hosted(s: Scenario, n: int, start_s: float) -> list[Row]:
    """:func:`_run_rig` for a hosted controller (rig_controllers.interface, as the node hosts it):
    the paper's columns of the trajectory from its internals of the same names, NaN for the others;
    a change of the controller's parameters (part "controller": the hosted controller's) redesigns it,
    its state carrying over, as in the node."""
    pp, ap, ep, rp, cp = s.plant, s.actuator, s.encoder, s.reference, s.controller
    params = s.hosted.params
    _same_period(s, params.dt)
    controller = registry.make(s.hosted.name, params)
    columns = paper_columns(controller.INTERNALS)
    noise = ep.noise(n)
    schedule = _Schedule(s.changes, cp.dt, start_s)
    x, a_state, c_state = plant.PendulumState(), act.ActuatorState(), controller.initial_state()
    rows = []
    for k in range(n):
        t = start_s + sample_time(k, cp.dt)
        due = schedule.due(k) if s.changes else ()
        if due:
            rp = changed(rp, [c for c in due if c.part == "reference"])
            if any(c.part == "controller" for c in due):
                params = changed(params, [c for c in due if c.part == "controller"])
                controller = registry.make(s.hosted.name, params)
        y = x.th3 if ep.ideal else enc.measure(ep, x.th3, noise[k, 2])
        y_d = reference(rp, t)
        out, update = host_output(controller, c_state, y, y_d)
        c_state = host_advance(controller, c_state, out, update)
        a_state, applied = act.apply(ap, a_state, out.u)
        g = applied.applied
        y_m, u_lc, u_dc, u_nn, e_hat1, e_hat2 = columns(out.internals)
        rows.append(Row(t, y_d, y, y_m, out.u, g, u_lc, u_dc, u_nn, e_hat1, e_hat2,
                        modelling_error(pp, cp, x, g, out.u), x.th1, x.th2, x.th3))
        x = plant.step(pp, x, g)
    return rows


ADVANCE_EVERY = 200
"""Steps of a batch between two calls of run_batch's ``advance``."""


def _groups(batch: list[Scenario]) -> list[list[int]]:
    """The indices of ``batch`` by BatchController's SHARED (the NN's shape): one batch each."""
    groups: dict[tuple, list[int]] = {}
    for i, s in enumerate(batch):
        groups.setdefault(tuple(getattr(s.controller, name) for name in SHARED), []).append(i)
    return list(groups.values())


def batch_steps(batch: list[Scenario], duration: float | None = None) -> int:
    """The steps :func:`run_batch` takes for ``batch``: each group's samples, one group after another."""
    n = steps_for(batch[0].duration if duration is None else duration, batch[0].controller.dt)
    return n * len(_groups(batch))


def run_batch(batch: list[Scenario], duration: float | None = None,
              advance: Callable[[int], None] | None = None) -> list[Trajectory]:
    """Simulate scenarios that may differ in their plant, their controller's parameters, their
    reference and the dead zone and limit of their memoryless amplifier, on arrays (BatchPlant,
    BatchController): the same step order and equations as :func:`run`, many times faster per
    run for a sweep or a study. Scenarios that differ in BatchController's SHARED (the NN's shape)
    run as separate batches, one after another; the trajectories come back in ``batch``'s order.
    ``advance(steps)`` is called every ADVANCE_EVERY steps of a batch, and with the rest at its
    end: :func:`batch_steps` in all (a progress bar's, counted in the run's own steps)."""
    if any(s.hosted is not None for s in batch):
        raise ValueError("run_batch: the batched loop is the paper's controller's; run a hosted controller with run")
    if any(s.nominal or not s.encoder.ideal or s.actuator.has_memory or s.changes for s in batch):
        raise ValueError("run_batch: the scenarios must be rigs with an ideal encoder, amplifiers without memory "
                         "and no parameter changes")
    if duration is None and len({s.duration for s in batch}) > 1:
        raise ValueError("run_batch: scenarios of different durations need a duration for all of them")
    out: list[Trajectory | None] = [None] * len(batch)
    for members in _groups(batch):
        for i, traj in zip(members, _run_group([batch[i] for i in members], duration, advance), strict=True):
            out[i] = traj
    return out


def _run_group(batch: list[Scenario], duration: float | None,
               advance: Callable[[int], None] | None) -> list[Trajectory]:
    """:func:`run_batch` for scenarios that share BatchController's SHARED."""
    dt = batch[0].controller.dt
    n = steps_for(batch[0].duration if duration is None else duration, dt)
    rig = plant.BatchPlant([s.plant for s in batch])
    designs = {p: ctl.Controller(p) for p in dict.fromkeys(s.controller for s in batch)}
    controller = BatchController([designs[s.controller] for s in batch])
    references = list(dict.fromkeys(s.reference for s in batch))
    which = np.array([references.index(s.reference) for s in batch])
    dead_zone = np.array([s.actuator.dead_zone for s in batch])
    u_lim = np.array([s.actuator.u_lim for s in batch])
    x = rig.initial_state()
    rows = np.empty((n, len(COLUMNS), len(batch)))
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging copy is expected, and reported
        for k in range(n):
            t = sample_time(k, dt)
            y = x.th3
            y_d = np.array([reference(r, t) for r in references])[which]
            out = controller.step(y, y_d)
            g = act.dead_zone_saturation_array(out.u, dead_zone, u_lim)
            row = Row(t, y_d, y, out.y_m, out.u, g, out.u_lc, out.u_dc, out.u_nn, out.e_hat1, out.e_hat2,
                      modelling_error(rig.params, controller.params, x, g, out.u), x.th1, x.th2, x.th3)
            for column, value in enumerate(row):
                rows[k, column] = value
            x = rig.step(x, g)
            if advance is not None and (k + 1) % ADVANCE_EVERY == 0:
                advance(ADVANCE_EVERY)
    if advance is not None and n % ADVANCE_EVERY:
        advance(n % ADVANCE_EVERY)
    return [Trajectory(s, dict(zip(COLUMNS, rows[:, :, i].T.copy(), strict=True))) for i, s in enumerate(batch)]


def _run_nominal(s: Scenario, controller: ctl.Controller, n: int, start_s: float) -> list[Row]:
    cp, rp = s.controller, s.reference
    model = plant_model(cp).discretize(cp.dt, "zoh")
    a11, a12, a21, a22 = (float(v) for v in model.A.ravel())
    b1, b2 = (float(v) for v in model.B.ravel())
    lim = cp.u_lim_hat
    x1 = x2 = 0.0
    c_state = controller.initial_state()
    schedule = _Schedule(s.changes, cp.dt, start_s)  # the reference's changes (Scenario.nominal_counterpart)
    rows = []
    for k in range(n):
        t = start_s + sample_time(k, cp.dt)
        rp = changed(rp, schedule.due(k)) if s.changes else rp
        y_d = reference(rp, t)
        c_state, out = ctl.step(controller, c_state, x1, y_d)
        u = out.u
        phi = u - act.saturation(u, lim)  # (37) with the plant equal to its model
        rows.append(Row(t, y_d, x1, out.y_m, u, u, out.u_lc, out.u_dc, out.u_nn, *out.e_hat, phi, 0.0, 0.0, x1))
        x1, x2 = a11 * x1 + a12 * x2 + b1 * u, a21 * x1 + a22 * x2 + b2 * u
    return rows
