"""Progress on a terminal (stderr, as tqdm decides) for `rig paper` and `rig bench`: a bar per
graph run, counted in its samples (graph.run's ``progress``), and one over repeated runs."""
from __future__ import annotations

from contextlib import contextmanager
from typing import Callable, Iterator

from tqdm import tqdm

from aofc_experiments.trajectory import steps_for


@contextmanager
def samples(desc: str, duration: float, dt: float) -> Iterator[Callable[[int], None]]:
    """A bar over a run of ``duration`` [s] at ``dt``: what to give graph.run as its progress."""
    total = steps_for(duration, dt)
    with tqdm(total=total, desc=desc, unit="sample", unit_scale=True, leave=False, disable=None) as bar:
        yield lambda done: bar.update(min(done, total) - bar.n)


def runs(desc: str, count: int) -> tqdm:
    """A bar over ``count`` runs (iterate it)."""
    return tqdm(range(count), desc=desc, unit="run", leave=False, disable=None)
