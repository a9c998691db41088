"""Three measurements behind the study's verdicts (docs/study.md, "Why the default reading misses
Figs. 12b and 13b"), each on the project's own modules:

1. Under σ-modification the NN's input weights N̂ decay as exp(−Γ_N k t); every hidden unit
   then outputs σ(0) = ½ and u_nn is one leaky integrator of the teaching signal r = Êᵀ P b̄:
   with S = Σ M̂_i, (32) gives Ṡ = −Γ_M (n r/2 + k S), so u_nn = S/2 = −(Γ_M n/4)/(s + Γ_M k) r.
2. Without u_dc the error dynamics (16) are those of A_m (eigenvalues 0, −c), for which (28)
   has no P > 0. Linearised (the plant as its model (36), no hedging, the NN as the integrator
   of 1), the loop u_nn → e → (ê, x_dc) → r → u_nn then has unstable poles: Fig. 13b's
   divergence is a linear instability, and Q moves these poles.
3. Condition (18), |∂φ/∂u| < 1, equivalently (20), |∂ẋ_r/∂u|/2 < b: with J = 0.0103 (what (35)
   and (36) imply) it fails; with the printed J = 0.103 it holds.
4. The collapsed NN is a fixed filter T(z) of Φ, too slow for Φ, and taught late by the observer
   (aofc_experiments.nn_filter, on finding 1's run).
5. Where each of Section V's seven claims holds: under the printed values, under an open choice
   (a named reading at departure 0), or only under a named departure (the presets of `--reading`,
   judged as the study judges a reading).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from aofc_controller.controller import Controller
from aofc_controller.design import Design, error_observer, lead, plant_model
from aofc_controller.params import ControllerParams
from pendulum_sim import actuator as act
from pendulum_sim.plant import J_IMPLIED, J_PRINTED, PendulumParams, PendulumState

from . import closed_loop, nn_filter
from .analysis import modelling_error
from .claims import CLAIMS, LONG, first_held
from .metrics import BAND_SPLIT_RAD_S, EDGE_WINDOW_S, phi_ratio, rms
from .readings import Reading, departure
from .trajectory import Trajectory

SETTLED_S = 20.0
"""[s] from which N̂ has decayed (exp(−0.65 · 20) ≈ 2e-6 of N̂(0)) and u_nn is compared with the integrator."""
LINEAR_U_V = 0.6
"""[V], a command inside both the amplifier's linear range (0.1–1.3 V) and ĝ's (below 1.2 V)."""


@dataclass(frozen=True)
class NnDecay:
    """Finding 1 on one 40-s proposed run; arrays per sample."""

    t: np.ndarray
    n_ratio: np.ndarray
    """‖N̂(t)‖/‖N̂(0)‖."""
    n_predicted: np.ndarray
    """exp(−Γ_N k t)."""
    u_nn: np.ndarray
    integrator: np.ndarray
    """u_nn predicted from SETTLED_S on: the Euler step of (32) with σ = ½ applied to r."""
    gain: float
    """Γ_M n/4 [1/s per unit of r]."""
    pole: float
    """Γ_M k [1/s]."""
    rms_difference: float
    rms_u_nn: float
    traj: Trajectory
    """The run itself (finding 4 reads it)."""


def settled_nn(p: ControllerParams) -> tuple[float, float]:
    """(gain, pole) of u_nn = −gain/(s + pole) r once N̂ ≈ 0 (finding 1): Γ_M n/4 and Γ_M k."""
    return p.gamma_m * p.n_hidden / 4.0, p.gamma_m * p.sigma_mod


def nn_decay(reading: Reading = Reading(), duration: float = LONG) -> NnDecay:
    scenario = reading.scenario("proposed", duration)
    p = scenario.controller
    norms, teaching = [], []

    def observe(state, out) -> None:
        norms.append(float(np.linalg.norm(state.N)))
        teaching.append(out.teaching)

    traj = closed_loop.run(scenario, observe=observe)
    t, u_nn = traj["t"], traj["u_nn"]
    n0 = float(np.linalg.norm(Controller(p).initial_state().N))
    gain, pole = settled_nn(p)
    first = int(np.searchsorted(t, SETTLED_S))
    predicted = np.full_like(u_nn, np.nan)
    predicted[first] = u_nn[first]
    for k in range(first, len(t) - 1):  # u_nn[k+1] = (1 − dt Γ k) u_nn[k] − dt Γ (n/4) r[k]
        predicted[k + 1] = (1.0 - p.dt * pole) * predicted[k] - p.dt * gain * teaching[k]
    late = slice(first, None)
    return NnDecay(t, np.array(norms) / n0, np.exp(-p.gamma_n * p.sigma_mod * (t + p.dt)), u_nn, predicted, gain,
                   pole, rms(u_nn[late] - predicted[late]), rms(u_nn[late]), traj)


def linear_loop(p: ControllerParams) -> np.ndarray:
    """The linearised loop of finding 2 as ẋ = A x, x = [e_1, e_2, ê_1, ê_2, x_dc, u_nn]: (16)
    with Φ = 0 and u_dc = K(e_1) only if p.use_dc, the observer (31), K(s)'s state (which runs
    either way, as in the controller), and u̇_nn = −Γ_M k u_nn − (Γ_M n/4) Êᵀ P b̄."""
    m, obs, k = plant_model(p), error_observer(p), lead(p.k_gain, p.k_zero, p.k_pole)
    pb = Design.from_params(p).p_b
    a = np.zeros((6, 6))
    b = m.B.ravel()
    a[0:2, 0:2] = m.A
    a[0:2, 5] = b                                # + b_m u_nn
    if p.use_dc:                                 # − b_m u_dc, u_dc = C_k x_dc + D_k e_1
        a[0:2, 0] -= b * k.D[0, 0]
        a[0:2, 4] -= b * k.C[0, 0]
    a[2:4, 2:4] = obs.A
    a[2:4, 0] = obs.B.ravel()                    # ê driven by e_1
    a[4, 4], a[4, 0] = k.A[0, 0], k.B[0, 0]      # x_dc driven by e_1
    gain, pole = settled_nn(p)
    a[5, 5] = -pole
    a[5, 2:5] = -gain * pb
    return a


def sketch_poles(reading: Reading = Reading(), use_dc: bool = False) -> np.ndarray:
    """Eigenvalues of :func:`linear_loop` under ``reading``, without u_dc (Fig. 13b) or with it."""
    return np.linalg.eigvals(linear_loop(replace(reading.controller(ControllerParams()), use_dc=use_dc)))


@dataclass(frozen=True)
class Condition:
    """Finding 3 at one inertia J = J1 = J2 = J3, at rest with u = LINEAR_U_V."""

    J: float
    dphi_du: float
    """∂φ/∂u of (18), φ = Φ − (u − ĝ(u)) of (17), Φ of (37) (analysis.modelling_error)."""
    dxr_du: float
    """∂ẋ_r/∂u = ∂θ̈3/∂u from the plant's (33)."""
    b: float
    """b = K_n of (36)."""

    @property
    def holds_18(self) -> bool:
        return abs(self.dphi_du) < 1.0

    @property
    def holds_20(self) -> bool:
        return abs(self.dxr_du) / 2.0 < abs(self.b)


def condition(J: float, controller: ControllerParams = ControllerParams(), delta: float = 1e-6) -> Condition:
    plant = replace(PendulumParams(), J1=J, J2=J, J3=J)
    actuator = act.ActuatorParams()
    rest = PendulumState()

    def phi(u: float) -> float:
        g = act.dead_zone_saturation(u, actuator.dead_zone, actuator.u_lim)
        return modelling_error(plant, controller, rest, g, u) - (u - act.saturation(u, controller.u_lim_hat))

    def accel(u: float) -> float:
        g = act.dead_zone_saturation(u, actuator.dead_zone, actuator.u_lim)
        return plant.derivative(*rest, plant.K_vt * g)[5]

    u = LINEAR_U_V
    return Condition(J, (phi(u + delta) - phi(u - delta)) / (2 * delta),
                     (accel(u + delta) - accel(u - delta)) / (2 * delta), controller.model_gain)


MOMENTS = (5.0, 10.0, 20.0, 40.0)
"""[s] at which findings.json gives ‖N̂‖/‖N̂(0)‖ and its prediction."""


def _poles(values: np.ndarray) -> list[list[float]]:
    return [[float(v.real), float(v.imag)] for v in sorted(values, key=lambda v: (-v.real, v.imag))]


def summary(decay: NnDecay, readings: dict[str, Reading], judged: dict[str, dict[str, object]]) -> dict[str, object]:
    """The findings' numbers (findings.json): the sketch's poles for each named reading, and, from
    ``judged`` (each named reading's row, as study.evaluate gives it), its claims."""
    at = [min(int(np.searchsorted(decay.t + (decay.t[1] - decay.t[0]), s - 1e-9)), len(decay.t) - 1)
          for s in MOMENTS]
    return {
        "nn_decay": {"gain": decay.gain, "pole": decay.pole, "settled_s": SETTLED_S,
                     "rms_difference": decay.rms_difference, "rms_u_nn": decay.rms_u_nn,
                     "moments_s": list(MOMENTS), "n_ratio": [float(decay.n_ratio[k]) for k in at],
                     "n_predicted": [float(decay.n_predicted[k]) for k in at]},
        "sketch": {name: {"params": asdict(r), "no_dc": _poles(sketch_poles(r)),
                          "proposed": _poles(sketch_poles(r, True))} for name, r in readings.items()},
        "condition": [{**asdict(c), "holds_18": c.holds_18, "holds_20": c.holds_20}
                      for c in (condition(J_IMPLIED), condition(J_PRINTED))],
        "nn_filter": filter_summary(decay.traj),
        "claims": {name: {"departure": departure(r), "claims": judged[name]["claims"],
                          "phi_ratio": phi_ratio(judged[name]["metrics"]["proposed"])}
                   for name, r in readings.items()},
    }


def where_it_holds(named: dict[str, dict[str, object]], claim: str) -> str:
    """Where ``claim`` holds among the named readings (finding 5): under the printed values (the
    default), under an open choice (departure 0), only under a departure (the smallest), or in none."""
    found = first_held(claim, named["default"]["claims"],
                       [(r["departure"], name, r["claims"]) for name, r in named.items() if name != "default"])
    if found is None:
        return "in none of the named readings"
    smallest, name = found
    if name is None:
        return "under the printed values"
    return f"under an open choice (`{name}`)" if smallest == 0.0 else \
        f"only under a departure (`{name}`, {smallest:.3g} decades)"


def filter_summary(traj: Trajectory) -> dict[str, object]:
    """Finding 4's numbers on ``traj`` (a proposed run of at least SETTLED_S plus a period)."""
    p = traj.scenario.controller
    found = nn_filter.harmonics(traj, SETTLED_S)
    model = nn_filter.response(p, found.omega)
    lag = nn_filter.observer_lag(traj, SETTLED_S)
    return {"gamma_m": p.gamma_m, "sigma_mod": p.sigma_mod, "bandwidth_rad_s": nn_filter.bandwidth(p),
            "split_rad_s": BAND_SPLIT_RAD_S,
            "energy_above": nn_filter.energy_above(traj), "edge_window_s": EDGE_WINDOW_S,
            "edge_share": nn_filter.edge_share(traj), "edge_slope": nn_filter.edge_slope(traj),
            "harmonics": [{"omega": float(w), "measured_gain": float(abs(m)), "model_gain": float(abs(t)),
                           "phase_difference_deg": float(np.degrees(np.angle(m / t))), "phi_v": float(a)}
                          for w, m, t, a in zip(found.omega, found.measured, model, found.phi, strict=True)],
            "observer_lag_s": lag.lag_s, "observer_error": lag.error, "observer_error_shifted": lag.error_shifted}


def markdown(numbers: dict[str, object]) -> str:
    """The findings as study.md's last section."""
    nn, lines = numbers["nn_decay"], ["", "## Why (aofc_experiments.findings; findings.png)", ""]
    ratios = ", ".join(f"{t:g} s: {m:.3g} (exp: {p:.3g})"
                       for t, m, p in zip(nn["moments_s"], nn["n_ratio"], nn["n_predicted"], strict=True))
    lines += [f"1. ‖N̂(t)‖/‖N̂(0)‖ in proposed, default reading: {ratios}. From {nn['settled_s']:g} s on, "
              f"u_nn = −{nn['gain']:g}/(s + {nn['pole']:g}) of Êᵀ P b̄ to {nn['rms_difference']:.2g} V rms "
              f"(u_nn itself: {nn['rms_u_nn']:.3g} V rms)."]
    lines.append("2. The linear sketch of the loop:")
    for name, sketch in numbers["sketch"].items():
        unstable = [f"{re:.3g} ± {abs(im):.3g}j" if im else f"{re:.3g}" for re, im in sketch["no_dc"]
                    if re >= 0.0 and im >= 0.0]
        lines.append(f"   - reading `{name}`: without u_dc, poles in the right half-plane: "
                     f"{', '.join(unstable) or 'none'}; with u_dc, largest real part "
                     f"{max(re for re, _ in sketch['proposed']):.3g}.")
    lines.append("3. Condition (18)/(20) on the plant's inertia:")
    for c in numbers["condition"]:
        lines.append(f"   - J = {c['J']:g}: ∂φ/∂u = {c['dphi_du']:.3g} ((18) {'holds' if c['holds_18'] else 'fails'}), "
                     f"|∂ẋ_r/∂u|/2 = {abs(c['dxr_du']) / 2:.3g} vs b = {c['b']:g} "
                     f"((20) {'holds' if c['holds_20'] else 'fails'}).")
    f = numbers["nn_filter"]
    worst_gain = max(abs(h["measured_gain"] / h["model_gain"] - 1.0) for h in f["harmonics"])
    worst_phase = max(abs(h["phase_difference_deg"]) for h in f["harmonics"])
    first, last = f["harmonics"][0]["omega"], f["harmonics"][-1]["omega"]
    lines += ["4. The collapsed NN is a fixed filter T(z) of Φ (aofc_experiments.nn_filter):",
              "   - T(z) from the controller's own matrices matches the run's u_nn/Φ at the square wave's "
              f"harmonics ({first:.3g} to {last:.3g} rad/s) to {100 * worst_gain:.2g}% in magnitude and "
              f"{worst_phase:.2g}° in phase.",
              f"   - Its bandwidth is {f['bandwidth_rad_s']:.3g} rad/s, while {100 * f['energy_above']:.0f}% of "
              f"Φ's energy lies above {f['split_rad_s']:g} rad/s; {100 * f['edge_share']:.0f}% of it is the "
              f"{1000 * f['edge_window_s']:g} ms after each edge, where Φ jumps by {f['edge_slope']:.3g} times the "
              f"jump of the applied voltage ((18) fails: ∂φ/∂u = {numbers['condition'][0]['dphi_du']:.3g}).",
              f"   - The observer's ê_2 trails e_2 = ẏ_m − ẏ by {1000 * f['observer_lag_s']:.3g} ms: "
              f"{100 * f['observer_error']:.2g}% rms error, {100 * f['observer_error_shifted']:.2g}% once shifted.",
              f"   - So under the printed Γ_M = {f['gamma_m']:g} I and k = {f['sigma_mod']:g} the NN cannot track Φ: "
              "σ-modification collapses it to T(z), whose gain falls off above "
              f"{f['bandwidth_rad_s']:.2g} rad/s, below most of Φ; a faster NN is taught "
              f"{1000 * f['observer_lag_s']:.2g} ms late (docs/study.md)."]
    named = numbers["claims"]
    lines += ["5. Where each of Section V's seven claims holds, by named reading (`--reading`; rms(Φ − u_nn)/rms(Φ) "
              "after Fig. 12b's mark):", "",
              "   | claim | figure | " + " | ".join(f"`{n}` ({r['departure']:.3g})" for n, r in named.items())
              + " | where it holds |",
              "   |---|---|" + ":---:|" * len(named) + "---|"]
    for c in CLAIMS:
        marks = ["✓" if r["claims"][c.name] else "✗" for r in named.values()]
        if c.name == "nn_tracks_phi":
            marks = [f"{m} ({r['phi_ratio']:.3g})" if r["phi_ratio"] is not None else m
                     for m, r in zip(marks, named.values(), strict=True)]
        lines.append(f"   | `{c.name}` | {c.figure} | " + " | ".join(marks) + f" | {where_it_holds(named, c.name)} |")
    return "\n".join(lines) + "\n"
