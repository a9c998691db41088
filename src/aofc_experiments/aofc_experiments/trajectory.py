"""A run as the metrics and figures see it: one row per sample, the same columns whichever
loop made it (headless, batched, nominal, or the node graph through its probe)."""
from __future__ import annotations

from array import array
from dataclasses import dataclass
from itertools import islice
from typing import Iterable, NamedTuple

import numpy as np

from .scenarios import Scenario


class Row(NamedTuple):
    """One sample k of a run (t_k = k·dt)."""

    t: float
    """time [s]"""
    y_d: float
    """reference [rad]"""
    y: float
    """measured output θ3 [rad]"""
    y_m: float
    """plant-model output (13) [rad]"""
    u: float
    """commanded voltage (15) [V]"""
    g_u: float
    """applied voltage g(u) [V]"""
    u_lc: float
    """baseline C(s) output (4) [V]"""
    u_dc: float
    """RIC K(s) output (25) [V]"""
    u_nn: float
    """NN output (23) [V]"""
    e_hat1: float
    """error-observer state ê1 (31) [rad]"""
    e_hat2: float
    """error-observer state ê2 (31) [rad/s]"""
    phi: float
    """true modelling error Φ of (37) [V] (analysis.modelling_error; the controller never sees it)"""
    theta1: float
    """true angle of disk 1 [rad]"""
    theta2: float
    """true angle of disk 2 [rad]"""
    theta3: float
    """true angle of disk 3 [rad] (y is its measurement)"""


COLUMNS = Row._fields
BLOCK_ROWS = 10_000
"""Rows Trajectory.from_rows converts to arrays at a time."""
PAPER_INTERNALS = ("y_m", "u_lc", "u_dc", "u_nn", "e_hat1", "e_hat2")
"""The columns that are internals of the paper's controller: a hosted controller fills those it has
of the same names, NaN the others (metrics.absent)."""


def paper_columns(internals: tuple[str, ...]):
    """A function from a controller's internals (values in the order of the names ``internals``) to
    the PAPER_INTERNALS columns, NaN for those it does not have."""
    where = [internals.index(name) if name in internals else None for name in PAPER_INTERNALS]
    nan = float("nan")
    return lambda values: tuple(nan if i is None else values[i] for i in where)


@dataclass(frozen=True)
class Trajectory:
    """A run: one array per name in COLUMNS, all of the same length."""

    scenario: Scenario
    data: dict[str, np.ndarray]

    @classmethod
    def from_rows(cls, scenario: Scenario, rows: Iterable[Row]) -> "Trajectory":
        """The rows (an iterator is taken BLOCK_ROWS at a time), at 8 bytes a cell: a row as a
        Python tuple costs about 40 times that, and an hour's run has 3.6 million."""
        rows = iter(rows)
        # one growing buffer a column, handed to numpy without a copy: blocks joined at the end would
        # hold the table twice (an hour's trajectory took its process to 1.1 GB)
        columns = [array("d") for _ in COLUMNS]
        while block := list(islice(rows, BLOCK_ROWS)):
            table = np.array(block, dtype=float).reshape(-1, len(COLUMNS))
            for column, values in zip(columns, table.T, strict=True):
                column.frombytes(values.tobytes())
        return cls(scenario, {name: np.frombuffer(column, dtype=float)
                              for name, column in zip(COLUMNS, columns, strict=True)})

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    def __len__(self) -> int:
        return len(self.data["t"])


def sample_time(k: int, dt: float) -> float:
    """t_k [s], computed from integer nanoseconds as a ROS clock carries it."""
    return (k * round(dt * 1e9)) / 1e9


def steps_for(duration: float, dt: float) -> int:
    """The samples of a run of ``duration`` [s]; ValueError for a duration that is not a
    finite number > 0."""
    if not (np.isfinite(duration) and duration > 0.0):
        raise ValueError(f"duration must be a finite number of seconds > 0, got {duration!r}")
    return int(round(duration / dt))
