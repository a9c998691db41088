"""Readings of the paper: the values Section V leaves open (the open choices) and, apart from
them, departures from the values it prints (Γ_M, Γ_N, k, the observer's poles, the NN's size, its
leak and its teaching signal); one Reading per way of filling them in, the spaces `rig study`
draws readings from, and the named presets of `--reading NAME`. A reading's distance from the
printed values (:func:`departure`) is zero for any reading of the open choices alone.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from aofc_controller.params import DISCRETIZATIONS, MODIFICATIONS, TEACHING, ControllerParams

from . import scenarios

_DEFAULT = ControllerParams()


@dataclass(frozen=True)
class Reading:
    """One filling-in of the open choices, and of the departures from the printed values; each
    field is the ControllerParams field of that name (its docstring gives units and equations),
    but observer_speed, the factor on both parts of the observer's printed poles. The defaults are
    the controller's, the printed values among them."""

    lyapunov_q1: float = _DEFAULT.lyapunov_q1
    lyapunov_q2: float = _DEFAULT.lyapunov_q2
    lyapunov_q3: float = _DEFAULT.lyapunov_q3
    delay_samples: int = _DEFAULT.delay_samples
    sigmoid_slope: float = _DEFAULT.sigmoid_slope
    init_weight_scale: float = _DEFAULT.init_weight_scale
    discretization: str = _DEFAULT.discretization
    gamma_m: float = _DEFAULT.gamma_m
    gamma_n: float = _DEFAULT.gamma_n
    sigma_mod: float = _DEFAULT.sigma_mod
    modification: str = _DEFAULT.modification
    observer_speed: float = 1.0
    n_hidden: int = _DEFAULT.n_hidden
    teaching: str = _DEFAULT.teaching

    def controller(self, base: ControllerParams) -> ControllerParams:
        """``base`` (its switches kept) with this reading's open choices and departures."""
        values = asdict(self)
        speed = values.pop("observer_speed")
        return replace(base, **values, observer_pole_re=speed * base.observer_pole_re,
                       observer_pole_im=speed * base.observer_pole_im)

    def scenario(self, name: str, duration: float | None = None) -> scenarios.Scenario:
        """The named scenario of Section V under this reading (and ``duration`` [s] if given)."""
        base = scenarios.get(name)
        return replace(base, controller=self.controller(base.controller),
                       duration=base.duration if duration is None else duration)


def describe(reading: Reading) -> str:
    """The fields in which ``reading`` differs from the defaults, as name=value, or "" for none."""
    changed = [(f.name, getattr(reading, f.name)) for f in fields(Reading)
               if getattr(reading, f.name) != getattr(_PRINTED, f.name)]
    return ", ".join(f"{name}={value:g}" if isinstance(value, float) else f"{name}={value}" for name, value in changed)


DEPARTURES = ("gamma_m", "gamma_n", "sigma_mod", "modification", "observer_speed", "n_hidden", "teaching")
"""The departures from the printed values, in the order of study.json's params."""
OPEN = tuple(f.name for f in fields(Reading) if f.name not in DEPARTURES)
"""The open choices, in the order of study.json's params and the study figure's panels."""
_PRINTED = Reading()


def departure(reading: Reading) -> float:
    """How far ``reading`` departs from the printed values: the decades between each numeric
    departure and its printed value (|log10(value/printed)|: Γ_M = 5 is one), plus one for each
    named choice (the leak, the teaching signal) that is not the printed one."""
    total = 0.0
    for name in DEPARTURES:
        mine, printed = getattr(reading, name), getattr(_PRINTED, name)
        total += (mine != printed) if isinstance(printed, str) else abs(math.log10(mine / printed))
    return float(total)


def shrink(reading: Reading) -> list[Reading]:
    """Readings that depart less from the printed values than ``reading`` does: each departure put
    back to its printed value alone, and every numeric departure halfway back (the geometric mean
    with the printed value, NN sizes rounded), the open choices kept."""
    out, halfway = [], {}
    for name in DEPARTURES:
        mine, printed = getattr(reading, name), getattr(_PRINTED, name)
        if mine == printed:
            continue
        out.append(replace(reading, **{name: printed}))
        if not isinstance(printed, str):
            middle = math.sqrt(mine * printed)
            halfway[name] = int(round(middle)) if isinstance(printed, int) else middle
    if halfway:
        out.append(replace(reading, **halfway))
    return out


STEPPED = ("gamma_m", "gamma_n", "sigma_mod", "observer_speed")
"""The departures :func:`steps` moves: the real-valued ones (the NN's sizes stay those of the space,
so that a task's readings keep sharing one batch's arrays)."""


def steps(reading: Reading, decades: float) -> list[Reading]:
    """The compass neighbours of ``reading``: each of STEPPED, printed or not, times 10**decades and
    10**-decades alone, the rest kept (a step that lands on the printed value gives the printed one)."""
    out = []
    for name in STEPPED:
        mine, printed = getattr(reading, name), getattr(_PRINTED, name)
        for sign in (1.0, -1.0):
            value = mine * 10.0 ** (sign * decades)
            out.append(replace(reading, **{name: printed if math.isclose(value, printed) else value}))
    return out


ALONE_DECADES = (0.25, 0.5, 0.75, 1.0)
"""The scan's steps [decades] of one real-valued departure alone, either way (near)."""
PAIR_DECADES = (0.5, 1.0)
"""The scan's steps [decades] of each real-valued departure of a pair, either way (near): a 4 × 4
grid per pair, up to one decade each, where the smallest departures that hold the claims lie
(`fig12`, Γ_M = 2.27 with k = 3.08, is 0.66 + 0.38 decades)."""


def near() -> list[Reading]:
    """The scan of a space with departures, before its draws: each departure alone (each of STEPPED
    at ±ALONE_DECADES, each other size or name), then each pair of STEPPED on the ±PAIR_DECADES grid;
    the open choices as printed. The smallest departures, laid out as a grid: a random draw over
    seven departures seldom lands this near the printed values."""
    def at(name: str, decades: float) -> float:
        return getattr(_PRINTED, name) * 10.0 ** decades

    signed = [sign * d for d in ALONE_DECADES for sign in (1.0, -1.0)]
    out = [replace(_PRINTED, **{name: at(name, d)}) for name in STEPPED for d in signed]
    space = DepartureSpace()
    out += [replace(_PRINTED, **{name: value}) for name, options in
            (("modification", space.modifications), ("n_hidden", space.hidden), ("teaching", space.teachings))
            for value in options if value != getattr(_PRINTED, name)]
    grid = [sign * d for d in PAIR_DECADES for sign in (1.0, -1.0)]
    for i, first in enumerate(STEPPED):
        for second in STEPPED[i + 1:]:
            out += [replace(_PRINTED, **{first: at(first, a), second: at(second, b)}) for a in grid for b in grid]
    return out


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


@dataclass(frozen=True)
class DepartureSpace:
    """Where `rig study --space departures` draws: some of the departures per reading (changed), each
    of them independently from:

    gamma: Γ_M and Γ_N each log-uniform 0.05–50: three decades around the printed 0.5.
    sigma_mod: k log-uniform 0.01–10: from a leak too weak to matter over 40 s to one that holds
        the weights near zero (the printed 1.3 is near the top).
    modifications: σ-modification (printed) or e-modification.
    observer_speed: log-uniform 0.25–10 on the printed poles (−82.12 ± 82.12j): from a quarter as
        fast to 10 times (−821 rad/s, still well inside the 1-kHz sampling, |p|·dt < 1.2).
    hidden: the neurons, one of these (the printed 20 among them): a few sizes, so that a task's readings share
        the arrays of one batch (closed_loop.run_batch runs each size apart).
    teachings: the printed Ê of (31), the observer with its input term, or d_eq from its
        correction term (ControllerParams.teaching).
    changed: how many of the seven departures a reading changes (the others keep their printed
        values), uniform over this range, which ones uniform: as many readings change one or two
        as change all seven, because the ranking prefers the smallest departure and a reading that
        changes all seven is seldom small. A changed choice is drawn among the values that are not
        the printed one (a name, a size: each equally likely) or over its whole range (a number).
    """

    gamma: tuple[float, float] = (0.05, 50.0)
    sigma_mod: tuple[float, float] = (0.01, 10.0)
    modifications: tuple[str, ...] = MODIFICATIONS
    observer_speed: tuple[float, float] = (0.25, 10.0)
    hidden: tuple[int, ...] = (5, 10, 20, 40, 80)
    teachings: tuple[str, ...] = TEACHING
    changed: tuple[int, int] = (1, len(DEPARTURES))


SPACES = {"open": "the open choices", "departures": "departures from the printed values",
          "all": "the open choices and departures from the printed values"}
"""What `rig study --space` varies, by name: the open choices (the printed values kept), the
departures (the open choices at their defaults), or both."""


def varied(space: str) -> tuple[str, ...]:
    """The fields of a Reading that ``space`` of SPACES draws."""
    return {"open": OPEN, "departures": DEPARTURES}.get(space, OPEN + DEPARTURES)


DEFAULT_BUDGET = 800
"""Readings `rig study` draws by default: within the 10 minutes asked for on a 2-core machine
(docs/study.md, "Measured")."""


def draw(count: int, seed: int, space: Space = Space(), which: str = "open",
         departures: DepartureSpace = DepartureSpace()) -> list[Reading]:
    """``count`` readings from ``space`` and ``departures``, varying what ``which`` of SPACES
    names: a pure function of the seed (the open choices drawn first, so that "open" readings are
    those of the open choices alone)."""
    if which not in SPACES:
        raise ValueError(f"unknown space {which!r}; choose one of: {', '.join(SPACES)}")
    rng = np.random.default_rng(seed)

    def log_uniform(bounds: tuple[float, float], n: int | tuple[int, int] = count) -> np.ndarray:
        return np.exp(rng.uniform(math.log(bounds[0]), math.log(bounds[1]), n))

    def pick(options: tuple) -> list:
        return [options[i] for i in rng.integers(0, len(options), count)]

    drawn: list[dict[str, object]] = [{} for _ in range(count)]
    if which != "departures":
        q = log_uniform(space.q, (count, 3))
        low, high = space.delay_samples
        delay = np.minimum(np.floor(log_uniform((low, high + 1))), high).astype(int)
        slope, scale = log_uniform(space.sigmoid_slope), log_uniform(space.init_weight_scale)
        method = pick(space.discretizations)
        for i, values in enumerate(drawn):
            values.update(lyapunov_q1=float(q[i, 0]), lyapunov_q2=float(q[i, 1]), lyapunov_q3=float(q[i, 2]),
                          delay_samples=int(delay[i]), sigmoid_slope=float(slope[i]),
                          init_weight_scale=float(scale[i]), discretization=method[i])
    if which != "open":
        gammas = log_uniform(departures.gamma, (count, 2))
        k, speed = log_uniform(departures.sigma_mod), log_uniform(departures.observer_speed)

        def pick_other(options: tuple, printed: object) -> list:
            return pick(tuple(o for o in options if o != printed))

        leak = pick_other(departures.modifications, _PRINTED.modification)
        hidden = pick_other(departures.hidden, _PRINTED.n_hidden)
        teaching = pick_other(departures.teachings, _PRINTED.teaching)
        low, high = departures.changed
        changes = rng.integers(low, high + 1, count)
        for i, values in enumerate(drawn):
            chosen = set(rng.choice(DEPARTURES, changes[i], replace=False))
            candidate = dict(gamma_m=float(gammas[i, 0]), gamma_n=float(gammas[i, 1]), sigma_mod=float(k[i]),
                             modification=leak[i], observer_speed=float(speed[i]), n_hidden=int(hidden[i]),
                             teaching=teaching[i])
            values.update({name: value for name, value in candidate.items() if name in chosen})
    return [Reading(**values) for values in drawn]


PRESETS: dict[str, Reading] = {
    "default": Reading(),
    "rate_weighted": Reading(lyapunov_q1=0.1, lyapunov_q2=4.0, lyapunov_q3=1.0),
    "fig12": Reading(gamma_m=2.2657918188004094, sigma_mod=3.082785817360152),  # 0.5·10^(21/32), 1.3·10^(3/8)
}
"""The readings `--reading NAME` offers (docs/study.md, "Which readings of the open choices reproduce
Section V"). default: the controller's defaults. rate_weighted: Q = diag(0.1, 4, 1) in (28),
the rate error e_2 weighted 40 times the position error e_1, the rest default. In `rig study`
(800 readings) the readings that reproduce six of the seven claims share q2 in 2-10 and a small
q1; this round one reproduces the six (Fig. 13b among them) with proposed's ss_error,
rms_vs_nominal and rms_phi_err all below the default's. fig12: the best reading of `rig study
--space departures --budget 200` (seed 0), the smallest departure from the printed values found
that holds all seven claims, Fig. 12b among them: Γ_M = 2.27 and k = 3.08 for the printed 0.5 and
1.3 (21/32 and 3/8 of a decade: departure 1.03; the study's reading 599, its values exactly;
docs/study.md, "Departures from the printed values: `--space departures`")."""


def preset(name: str) -> Reading:
    """The preset of that name; ValueError naming the choices otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown reading {name!r}; choose one of: {', '.join(PRESETS)}") from None
