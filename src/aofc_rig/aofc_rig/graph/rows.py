"""A run's trajectory rebuilt from what observed it: each loop topic's values by stamp, from a
probe's records or a recorder's bag, as the headless loop's rows (aofc_experiments.trajectory)."""
from __future__ import annotations

from typing import Iterable, Iterator

from aofc_experiments.analysis import modelling_error
from aofc_experiments.scenarios import Scenario
from aofc_experiments.trajectory import Row, Trajectory
from aofc_rig.graph.plan import GraphError
from pendulum_sim.plant import PendulumState
from rig_common import cdr, topics


def trajectory(scenario: Scenario, rows: dict[str, dict[int, tuple]], lockstep: bool) -> Trajectory:
    """The run's trajectory (:func:`trajectory_rows`) from each loop topic's values by stamp
    (``rows``, by topic name: a Probe's, or a bag's)."""
    stamps = sorted(set().union(*(rows[t.name] for t in topics.SAMPLES)))
    groups = ((ns, {t.name: rows[t.name][ns] for t in topics.SAMPLES if ns in rows[t.name]}) for ns in stamps)
    return Trajectory.from_rows(scenario, trajectory_rows(scenario, groups, lockstep))


def trajectory_rows(scenario: Scenario, groups: Iterable[tuple[int, dict[str, tuple]]], lockstep: bool
                    ) -> Iterator[Row]:
    """Rows for the samples that were answered, in stamp order, from the loop topics' values at
    each stamp (``groups``, in stamp order, as rig_bag.tables.by_stamp streams them). Lockstep:
    every sample has its reference of the same stamp (GraphError otherwise), and t = 0 at the first
    sample. Realtime: the reference the controller answered with (its internals' y_d), t = 0 where
    the reference's own time starts (its first message, y_d(0)), so that the metrics find its edges
    where they are even when the plant started later; a sample the loop did not answer is left out."""
    encoders, reference = topics.ENCODERS.name, topics.REFERENCE.name
    answers = (topics.GROUND_TRUTH_TOPIC.name, topics.COMMAND.name, topics.APPLIED.name, topics.INTERNALS_TOPIC.name)
    origin = first_sample = None
    waiting: list[tuple[int, tuple]] = []  # realtime rows before the reference's first message
    for ns, group in groups:
        if origin is None and not lockstep and reference in group:
            origin = ns
        if encoders not in group:
            continue
        first_sample = ns if first_sample is None else first_sample
        if origin is None and lockstep:
            origin = ns
        if not all(name in group for name in answers):
            if lockstep:
                raise GraphError(f"lockstep: sample {ns} ns was not answered on every topic")
            continue
        truth, command, applied, internals = (group[name] for name in answers)
        u_lc, u_dc, u_nn, y_m, _, e_hat1, e_hat2, y_d = internals
        if lockstep and group.get(reference, (None,))[0] != y_d:
            raise GraphError(f"lockstep: the sample at {ns / cdr.NS_PER_S:.3f} s was not answered with its reference")
        x = PendulumState(*truth)
        u, g = command[0], applied[0]
        values = (y_d, group[encoders][2], y_m, u, g, u_lc, u_dc, u_nn, e_hat1, e_hat2,
                  modelling_error(scenario.plant, scenario.controller, x, g, u), x.th1, x.th2, x.th3)
        if origin is None:
            waiting.append((ns, values))
            continue
        for early, before in waiting:
            yield Row((early - origin) / cdr.NS_PER_S, *before)
        waiting = []
        yield Row((ns - origin) / cdr.NS_PER_S, *values)
    origin = first_sample if origin is None else origin  # realtime without a reference message
    for early, before in waiting:
        yield Row((early - origin) / cdr.NS_PER_S, *before)
