"""The study's figure: where in the choices it varied each claim holds.

One panel per choice (the open ones, the departures, or both: study.varied): its range cut into
bins (log-spaced, as it is drawn) or its values, and per claim the fraction of the readings in
each bin for which the claim holds; the last row is all claims at once. A last panel counts the
readings by claims reproduced.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .claims import BOUND_U_V, LONG, NAMES
from .readings import SPACES, DepartureSpace, Space, varied

BINS = 6
LISTED = ("discretization", "modification", "teaching", "n_hidden")
"""The choices drawn from a list of values, binned by them."""


def _bounds(choice: str, space: Space, departures: DepartureSpace) -> tuple:
    """A numeric choice's drawn range (low, high), or the values of one of LISTED."""
    listed = {"discretization": space.discretizations, "modification": departures.modifications,
              "teaching": departures.teachings, "n_hidden": departures.hidden}
    if choice in listed:
        return listed[choice]
    if choice.startswith("lyapunov_q"):
        return space.q
    if choice.startswith("gamma_"):
        return departures.gamma
    return getattr(space, choice, None) or getattr(departures, choice)


def _held(readings: list[dict], choice: str, space: Space, departures: DepartureSpace
          ) -> tuple[np.ndarray, list[str]]:
    """(rows × bins) fractions of readings holding each claim (and all of them), and bin labels."""
    values = [r["params"][choice] for r in readings]
    bounds = _bounds(choice, space, departures)
    if choice in LISTED:
        labels = [str(v) for v in bounds]
        which = np.array([labels.index(str(v)) for v in values])
    else:
        low, high = bounds
        edges = np.geomspace(low, high + (1 if choice == "delay_samples" else 0), BINS + 1)
        labels = [f"{a:.2g}" for a in edges[:-1]]
        which = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, BINS - 1)
    held = np.array([[r["claims"][n] for n in NAMES] + [all(r["claims"].values())] for r in readings], dtype=float)
    table = np.full((held.shape[1], len(labels)), np.nan)
    for b in range(len(labels)):
        if np.any(which == b):
            table[:, b] = held[which == b].mean(axis=0)
    return table, labels


def drawn(document: dict[str, object]) -> list[dict[str, object]]:
    """The drawn readings of study.json's ``readings`` (neither scanned nor refined): a fair sample
    of the space, which the shares of study.md's first table and study.png count."""
    return [r for r in document["readings"] if "parent" not in r and "scan" not in r]


def draw(document: dict, path: Path, space: Space = Space(), departures: DepartureSpace = DepartureSpace()) -> Path:
    from .plots import plt, save_figure

    readings = drawn(document)
    choices = varied(document["space"])
    columns = 4
    rows = math.ceil((len(choices) + 1) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(17, 4.25 * rows), constrained_layout=True)
    image = None
    for i, (ax, choice) in enumerate(zip(axes.flat, choices, strict=False)):
        table, labels = _held(readings, choice, space, departures)
        image = ax.imshow(table, vmin=0.0, vmax=1.0, cmap="viridis", aspect="auto")
        ax.set_xticks(range(len(labels)), labels, fontsize=8)
        ax.set_yticks(range(len(NAMES) + 1), [*NAMES, "all seven"] if i % columns == 0 else [""] * (len(NAMES) + 1),
                      fontsize=8)
        ax.set_title(f"{choice} (default {document['default']['params'][choice]})", fontsize=9)
        ax.set_xlabel("" if choice in LISTED else "bin from")
    for ax in axes.flat[len(choices):-1]:
        ax.axis("off")
    counts = [sum(r["claims"].values()) for r in readings]
    last = axes.flat[-1]
    last.bar(range(len(NAMES) + 1), [counts.count(n) for n in range(len(NAMES) + 1)], color="tab:blue")
    last.axvline(sum(document["default"]["claims"].values()), color="tab:red", linestyle="--", label="default")
    last.set_xlabel("claims reproduced")
    last.set_ylabel("readings")
    last.legend(fontsize=8)
    fig.colorbar(image, ax=list(axes.flat[:len(choices)]), shrink=0.6,
                 label="fraction of readings in the bin where the claim holds")
    fig.suptitle(f"Which readings of {SPACES[document['space']]} reproduce Section V: {len(readings)} readings, "
                 f"seed {document['seed']}")
    return save_figure(fig, path)


def findings(decay, numbers: dict, document: dict, path: Path) -> Path:
    """The four findings (aofc_experiments.findings): N̂'s decay, u_nn as an integrator of r, the
    linear sketch's poles without u_dc, what they say across the study, condition (18) over J, and
    the collapsed NN as the filter T(z) of Φ (gain, phase), the observer's lag, Φ's spike at an edge."""
    from aofc_controller.params import ControllerParams

    from .findings import condition, sketch_poles
    from .plots import plt, save_figure
    from .readings import Reading

    observer = ControllerParams().observer_poles[0]

    fig, axes = plt.subplots(3, 3, figsize=(17, 13.5), constrained_layout=True)
    (a, b, c), (d, e, f), (g, h, i) = axes
    a.semilogy(decay.t, decay.n_ratio, label="measured ‖N̂(t)‖/‖N̂(0)‖")
    a.semilogy(decay.t, decay.n_predicted, "--", label=f"exp(−Γ_N k t), Γ_N k = {decay.pole:g}/s")
    a.set(xlabel="time [s]", title="1. N̂ decays under σ-modification (proposed, default reading)")
    a.legend(fontsize=8)
    window = (decay.t >= 20.0) & (decay.t < 30.0)
    b.plot(decay.t[window], decay.u_nn[window], label="u_nn of the run")
    b.plot(decay.t[window], decay.integrator[window], "--",
           label=f"−{decay.gain:g}/(s + {decay.pole:g}) of Êᵀ P b̄ (from {decay.t[window][0]:g} s)")
    b.set(xlabel="time [s]", ylabel="V", title=f"1. u_nn is one leaky integrator: rms difference "
                                               f"{decay.rms_difference:.2g} V of {decay.rms_u_nn:.2g} V")
    b.legend(fontsize=8)
    for name, sketch in numbers["sketch"].items():
        for key, marker, what in (("no_dc", "x", "without"), ("proposed", "o", "with")):
            re, im = np.array(sketch[key]).T
            c.scatter(re, im, marker=marker, label=f"{name}, {what} u_dc")
    c.axvline(0.0, color="k", linewidth=0.8)
    c.set(xlim=(-40, 5), xlabel="Re [1/s]", ylabel="Im [rad/s]",
          title=f"2. poles of the linearised loop (observer: {observer.real:g} ± {abs(observer.imag):g}j)")
    c.legend(fontsize=8)
    rows = [document["default"], *document["readings"]]
    growth = [max(sketch_poles(Reading(**r["params"])).real) for r in rows]
    held = np.array([r["claims"]["no_dc_bounded_oscillatory"] for r in rows])
    peak = np.array([r["metrics"]["no_dc"]["max_abs_u"] for r in rows], dtype=float)  # None (NaN): diverged
    peak = np.where(np.isfinite(peak), np.minimum(peak, 1e3), 1e3)
    for mask, label, color in ((held, "no_dc bounded and oscillating", "tab:green"),
                               (~held, "not (diverged, or too calm)", "tab:red")):
        d.scatter(np.array(growth)[mask], peak[mask], s=8, color=color, label=label)
    d.set(yscale="log", xlabel="largest Re of the sketch's poles without u_dc [1/s]",
          ylabel=f"no_dc max |u| over {LONG:g} s [V] (diverged or above 1e3: 1e3)",
          title="2. across the study's readings")
    d.axvline(0.0, color="k", linewidth=0.8)
    d.axhline(BOUND_U_V, color="k", linestyle=":", linewidth=0.8)
    d.legend(fontsize=8)
    inertias = np.geomspace(0.005, 0.2, 200)
    conditions = [condition(J) for J in inertias]
    e.semilogx(inertias, [abs(x.dphi_du) for x in conditions], label="|∂φ/∂u| (18)")
    e.semilogx(inertias, [abs(x.dxr_du) / 2 / x.b for x in conditions], label="|∂ẋ_r/∂u| / (2 b) (20)")
    e.axhline(1.0, color="k", linewidth=0.8)
    for row in numbers["condition"]:
        e.axvline(row["J"], color="tab:gray", linestyle=":")
        e.annotate(f"J = {row['J']:g}: ∂φ/∂u = {row['dphi_du']:.2f}", (row["J"], 2.5), fontsize=8, rotation=90)
    e.set(xlabel="J = J1 = J2 = J3 [kg m²]", ylim=(0, 4), title="3. condition (18)/(20) holds below the line")
    e.legend(fontsize=8)
    _filter_panels(decay.traj, numbers["nn_filter"], f, g, h, i)
    return save_figure(fig, path)


def _filter_panels(traj, found: dict, gain_ax, phase_ax, observer_ax, spike_ax) -> None:
    """Finding 4's panels: T(z) against the run's u_nn/Φ (gain, phase), ê_2 against e_2 and Φ
    against u_nn over the first edge after SETTLED_S."""
    from .findings import SETTLED_S
    from .nn_filter import response

    p = traj.scenario.controller
    omega = np.geomspace(0.3, 100.0, 400)
    model = response(p, omega)
    rows = found["harmonics"]
    at = np.array([r["omega"] for r in rows])
    gain_ax.loglog(omega, np.abs(model), label="T(z) from the controller's matrices")
    gain_ax.loglog(at, [r["measured_gain"] for r in rows], "o", label="u_nn/Φ of the run, per harmonic")
    gain_ax.axvline(found["bandwidth_rad_s"], color="tab:gray", linestyle=":",
                    label=f"bandwidth {found['bandwidth_rad_s']:.3g} rad/s")
    gain_ax.set(xlabel="ω [rad/s]", ylabel="|u_nn/Φ|",
                title=f"4. the collapsed NN is T(z); {100 * found['energy_above']:.0f}% of Φ lies above "
                      f"{found['split_rad_s']:g} rad/s")
    gain_ax.legend(fontsize=8)
    measured_phase = np.degrees(np.angle(response(p, at))) + np.array([r["phase_difference_deg"] for r in rows])
    phase_ax.semilogx(omega, np.degrees(np.unwrap(np.angle(model))), label="T(z)")
    phase_ax.semilogx(at, np.degrees(np.unwrap(np.radians(measured_phase))), "o", label="the run")
    phase_ax.set(xlabel="ω [rad/s]", ylabel="phase [°]", title="4. ... in phase")
    phase_ax.legend(fontsize=8)
    dt = p.dt
    edge = SETTLED_S + traj.scenario.reference.half_period
    window = (traj["t"] >= edge - 0.05) & (traj["t"] < edge + 0.15)
    t_ms = 1000.0 * (traj["t"][window] - edge)
    e_2 = np.gradient(traj["y_m"] - traj["y"], dt)[window]
    observer_ax.plot(t_ms, e_2, label="e_2 = ẏ_m − ẏ (central difference)")
    observer_ax.plot(t_ms, traj["e_hat2"][window], "--",
                     label=f"ê_2 of (31): {1000 * found['observer_lag_s']:.3g} ms late")
    observer_ax.set(xlabel=f"ms after the edge at {edge:g} s", ylabel="rad/s", title="4. the observer's rate lags")
    observer_ax.legend(fontsize=8)
    spike_ax.plot(t_ms, traj["phi"][window], label="Φ")
    spike_ax.plot(t_ms, traj["u_nn"][window], label="u_nn")
    spike_ax.plot(t_ms, (traj["u_nn"] - traj["u_dc"])[window], label="u_nn − u_dc")
    spike_ax.axvspan(0.0, 1000.0 * found["edge_window_s"], color="tab:gray", alpha=0.2,
                     label=f"{1000 * found['edge_window_s']:g} ms: {100 * found['edge_share']:.0f}% of Φ's energy")
    spike_ax.set(xlabel=f"ms after the edge at {edge:g} s", ylabel="V",
                 title=f"4. Φ jumps {found['edge_slope']:.3g} × the applied voltage's jump ((18) fails)")
    spike_ax.legend(fontsize=8)
