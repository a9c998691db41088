"""Readings of the paper's open choices: the values Section V leaves open, one Reading per
way of filling them in, the space `rig study` draws readings from, and the named presets of
`--reading NAME`. The printed values (gains, Γ, k, L, the plant) are never part of a reading.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from aofc_controller.params import DISCRETIZATIONS, ControllerParams

from . import scenarios

_DEFAULT = ControllerParams()


@dataclass(frozen=True)
class Reading:
    """One filling-in of the open choices; each field is the ControllerParams field of that
    name (its docstring gives units and equations). The defaults are the controller's."""

    lyapunov_q1: float = _DEFAULT.lyapunov_q1
    lyapunov_q2: float = _DEFAULT.lyapunov_q2
    lyapunov_q3: float = _DEFAULT.lyapunov_q3
    delay_samples: int = _DEFAULT.delay_samples
    sigmoid_slope: float = _DEFAULT.sigmoid_slope
    init_weight_scale: float = _DEFAULT.init_weight_scale
    discretization: str = _DEFAULT.discretization

    def controller(self, base: ControllerParams) -> ControllerParams:
        """``base`` (its switches and printed values kept) with this reading's open choices."""
        return replace(base, **asdict(self))

    def scenario(self, name: str, duration: float | None = None) -> scenarios.Scenario:
        """The named scenario of Section V under this reading (and ``duration`` [s] if given)."""
        base = scenarios.get(name)
        return replace(base, controller=self.controller(base.controller),
                       duration=base.duration if duration is None else duration)


OPEN = tuple(f.name for f in fields(Reading))
"""The open choices, in the order of study.json's params and the study figure's panels."""


@dataclass(frozen=True)
class Space:
    """Where `rig study` draws readings, each choice independently:

    q: each of q1, q2, q3 log-uniform (the issue's 0.01–100: four decades around Q = I).
    delay_samples: d log-uniform over the integers 1–50 (1–50 ms): from adjacent samples to η
        spanning 250 ms, longer than the 0.23-s period of the faster flexible mode.
    sigmoid_slope: log-uniform 0.1–10: a decade either side of 1, from a σ that is nearly
        linear over inputs of O(1) (rad, V) to one that is nearly a step.
    init_weight_scale: log-uniform 0.05–5: a decade either side of 0.5.
    discretizations: ZOH or Tustin for C(s) and K(s), equally likely.
    """

    q: tuple[float, float] = (0.01, 100.0)
    delay_samples: tuple[int, int] = (1, 50)
    sigmoid_slope: tuple[float, float] = (0.1, 10.0)
    init_weight_scale: tuple[float, float] = (0.05, 5.0)
    discretizations: tuple[str, ...] = DISCRETIZATIONS


DEFAULT_BUDGET = 800
"""Readings `rig study` draws by default: within the 10 minutes asked for on a 2-core machine
(docs/study.md, "Measured")."""


def draw(count: int, seed: int, space: Space = Space()) -> list[Reading]:
    """``count`` readings from ``space``: a pure function of the seed."""
    rng = np.random.default_rng(seed)

    def log_uniform(bounds: tuple[float, float], n: int | tuple[int, int] = count) -> np.ndarray:
        return np.exp(rng.uniform(math.log(bounds[0]), math.log(bounds[1]), n))

    q = log_uniform(space.q, (count, 3))
    low, high = space.delay_samples
    delay = np.minimum(np.floor(log_uniform((low, high + 1))), high).astype(int)
    slope, scale = log_uniform(space.sigmoid_slope), log_uniform(space.init_weight_scale)
    method = rng.integers(0, len(space.discretizations), count)
    return [Reading(*map(float, q[i]), int(delay[i]), float(slope[i]), float(scale[i]),
                    space.discretizations[method[i]]) for i in range(count)]


PRESETS: dict[str, Reading] = {
    "default": Reading(),
    "rate_weighted": Reading(lyapunov_q1=0.1, lyapunov_q2=4.0, lyapunov_q3=1.0),
}
"""The readings `--reading NAME` offers (docs/study.md, "Which readings of the open choices reproduce
Section V"). default: the controller's defaults. rate_weighted: Q = diag(0.1, 4, 1) in (28),
the rate error e_2 weighted 40 times the position error e_1, the rest default. In `rig study`
(800 readings) the readings that reproduce six of the seven claims share q2 in 2-10 and a small
q1; this round one reproduces the six (Fig. 13b among them) with proposed's ss_error,
rms_vs_nominal and rms_phi_err all below the default's."""


def preset(name: str) -> Reading:
    """The preset of that name; ValueError naming the choices otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown reading {name!r}; choose one of: {', '.join(PRESETS)}") from None
