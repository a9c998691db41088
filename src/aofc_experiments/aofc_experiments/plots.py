"""Figures (matplotlib, no display needed): a run's outputs, and the panels of Figs. 9-14."""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from aofc_controller.params import ControllerParams  # noqa: E402
from pendulum_sim.actuator import ActuatorParams  # noqa: E402
from pendulum_sim.plant import PendulumParams  # noqa: E402

from . import frequency  # noqa: E402
from .trajectory import Trajectory  # noqa: E402

DPI = 110
OFF_SCALE = 10.0
"""A curve beyond this many times the reference amplitude (a diverging run) is clipped to
that range, with its true peak in the legend, so the other curves stay readable."""

LABELS = {
    "y_d": ("$y_d$ (reference)", dict(color="0.55", lw=1.0)),
    "y_m": ("$y_m$ (hedged plant model)", dict(ls="--", lw=1.2)),
    "y": (r"$y = \theta_3$ (rig)", dict(lw=1.2)),
    "u": ("$u$ (command)", dict(lw=1.0)),
    "g_u": ("$g(u)$ (applied)", dict(lw=1.0, alpha=0.85)),
    "phi": (r"$\Phi$ (true modelling error (37))", dict(lw=1.0)),
    "u_nn": ("$u_{nn}$ (NN output)", dict(lw=1.0, alpha=0.85)),
    "compensation": ("$u_{nn} - u_{dc}$ (the compensation of (16))", dict(lw=1.0, alpha=0.85)),
}
DERIVED = {"compensation": lambda traj: traj["u_nn"] - traj["u_dc"]}
"""Curves that are not columns of a Trajectory, by the name LABELS gives them."""
UNITS = {"angle": "angle [rad]", "voltage": "voltage [V]", "phi": r"$\Phi$, $u_{nn}$ [V]",
         "phi_compensation": r"$\Phi$, $u_{nn}$, $u_{nn} - u_{dc}$ [V]"}


@dataclass(frozen=True)
class Panel:
    """One time-series figure: (scenario, column, label or None for the default) per curve."""

    file: str
    title: str
    curves: tuple[tuple[str, str, str | None], ...]
    unit: str

    @property
    def scenarios(self) -> set[str]:
        return {name for name, _, _ in self.curves}


def _outputs(file: str, title: str, name: str) -> Panel:
    return Panel(file, title, ((name, "y_d", None), (name, "y_m", None), (name, "y", None)), "angle")


def _signals(file: str, title: str, name: str, first: str, second: str, unit: str) -> Panel:
    return Panel(file, title, ((name, first, None), (name, second, None)), unit)


PANELS = (
    Panel("fig11a", "Fig. 11(a): nominal loop response and the output regulated only by $u_{lc}$",
          (("baseline", "y_d", None), ("nominal", "y", "$y$ nominal: plant model (36) with $C(s)$"),
           ("baseline", "y", r"$y = \theta_3$: rig with $C(s)$ alone")), "angle"),
    _outputs("fig11b", "Fig. 11(b): output with the proposed scheme $u = u_{lc} + u_{dc} - u_{nn}$", "proposed"),
    _signals("fig12a", "Fig. 12(a): $u$ and $g(u)$, proposed scheme", "proposed", "u", "g_u", "voltage"),
    Panel("fig12b", r"Fig. 12(b): $\Phi$ and $u_{nn}$ (and $u_{nn} - u_{dc}$), proposed scheme",
          (("proposed", "phi", None), ("proposed", "u_nn", None), ("proposed", "compensation", None)),
          "phi_compensation"),
    _outputs("fig13a", "Fig. 13(a): output without $u_{nn}$", "no_nn"),
    _outputs("fig13b", "Fig. 13(b): output without $u_{dc}$", "no_dc"),
    _outputs("fig14a", "Fig. 14(a): 3 rad, output without CH", "large_no_ch"),
    _outputs("fig14b", "Fig. 14(b): 3 rad, output with CH", "large_ch"),
    _signals("fig14c", "Fig. 14(c): 3 rad, $u$ and $g(u)$ without CH", "large_no_ch", "u", "g_u", "voltage"),
    _signals("fig14d", "Fig. 14(d): 3 rad, $u$ and $g(u)$ with CH", "large_ch", "u", "g_u", "voltage"),
    _signals("fig14e", r"Fig. 14(e): 3 rad, $\Phi$ and $u_{nn}$ without CH", "large_no_ch", "phi", "u_nn", "phi"),
    _signals("fig14f", r"Fig. 14(f): 3 rad, $\Phi$ and $u_{nn}$ with CH", "large_ch", "phi", "u_nn", "phi"),
)
EXTRAS = ("backlash", "hysteresis", "rate_limit", "sensor_noise")
"""Beyond the paper: each drawn against its ``_baseline`` twin in ``extra_nonlinearities.png``."""


def save_figure(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _draw(ax, traj: Trajectory, column: str, label: str | None, scale: float) -> None:
    """One curve, clipped to ±OFF_SCALE·scale if it runs off (its true peak then in the label)."""
    default, style = LABELS[column]
    values = DERIVED[column](traj) if column in DERIVED else traj[column]
    peak = float(np.max(np.abs(values))) if len(values) else 0.0
    label = label or default
    if peak > OFF_SCALE * scale:
        values = np.clip(values, -OFF_SCALE * scale, OFF_SCALE * scale)
        label += f" (clipped; peak {peak:.3g})"
    ax.plot(traj["t"], values, label=label, **style)


def _finish(ax, title: str, ylabel: str, xlabel: str = "time [s]") -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", framealpha=0.9, fontsize=8)


def panel(spec: Panel, runs: dict[str, Trajectory], out: Path, note: str = "") -> Path:
    """``out/<file>.png`` for one Panel (``note`` after its title, e.g. the reading it ran under)."""
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    for name, column, label in spec.curves:
        traj = runs[name]
        scale = max(traj.scenario.reference.amplitude, 1.0) if spec.unit == "angle" else traj.scenario.actuator.u_lim
        _draw(ax, traj, column, label, scale)
    _finish(ax, spec.title + note, UNITS[spec.unit])
    return save_figure(fig, out / f"{spec.file}.png")


def outputs(traj: Trajectory, path: Path) -> Path:
    """y_d, y and y_m of one run against time, as in Fig. 11(b); returns the path written."""
    spec = _outputs(path.stem, f"{traj.scenario.name}: {traj.scenario.description}", traj.scenario.name)
    return panel(spec, {traj.scenario.name: traj}, path.parent)


def extra_nonlinearities(runs: dict[str, Trajectory], out: Path) -> Path:
    """Beyond the paper: y of the proposed scheme and of C(s) alone for each extra nonlinearity."""
    fig, axes = plt.subplots(len(EXTRAS), 1, figsize=(8, 2.6 * len(EXTRAS)), sharex=True, constrained_layout=True)
    for ax, name in zip(axes, EXTRAS, strict=True):
        proposed, baseline = runs[name], runs[f"{name}_baseline"]
        ax.plot(proposed["t"], proposed["y_d"], label=LABELS["y_d"][0], **LABELS["y_d"][1])
        ax.plot(baseline["t"], baseline["y"], lw=1.1, label="$y$, $C(s)$ alone")
        ax.plot(proposed["t"], proposed["y"], lw=1.1, label="$y$, proposed scheme")
        _finish(ax, proposed.scenario.description.removeprefix("proposed scheme, "), UNITS["angle"])
        ax.label_outer()
    return save_figure(fig, out / "extra_nonlinearities.png")


def _bode_axes(title: str):
    fig, (mag, phase) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
    mag.set_title(title, fontsize=10)
    mag.set_ylabel("magnitude [dB]")
    phase.set_ylabel("phase [deg]")
    phase.set_xlabel("frequency [rad/s]")
    for ax in (mag, phase):
        ax.grid(True, which="both", alpha=0.3)
    return fig, mag, phase


def _bode_curve(mag, phase, w, h, label: str, **style) -> None:
    mag.semilogx(w, 20.0 * np.log10(np.abs(h)), label=label, **style)
    phase.semilogx(w, np.degrees(np.unwrap(np.angle(h))), label=label, **style)


def bode(out: Path) -> Path:
    """Fig. 9: the 6th-order model (35) as printed, (33) linearized, the plant model (36), and the
    response measured on the emulated rig (dead zone off): without friction, it checks the
    integration against the linearization; with the friction (34), what the controller faces.
    All for the paper's constants."""
    plant, amp, controller = PendulumParams(), ActuatorParams(), ControllerParams()
    w = np.geomspace(0.3, 100.0, 800)
    fig, mag, phase = _bode_axes("Fig. 9: open-loop Bode plots, $\\theta_3 / g(u)$")
    _bode_curve(mag, phase, w, frequency.eq35(w), "6th-order model (35), as printed", color="0.6", lw=2.0)
    _bode_curve(mag, phase, w, frequency.linearized(plant, w), "(33) linearized, $J_i$ = 0.0103", lw=1.2)
    _bode_curve(mag, phase, w, frequency.plant_model(controller, w), "plant model (36)", ls="--", lw=1.4)
    for lugre, label, marker in ((False, "rig measured, viscous friction only", "o"),
                                 (True, "rig measured, with friction (34)", "x")):
        wm, hm = frequency.measure(replace(plant, lugre=lugre), amp)
        _bode_curve(mag, phase, wm, hm, f"{label} (1 V multisine)", ls="none", marker=marker, ms=4)
    mag.legend(loc="lower left", fontsize=8, framealpha=0.9)
    return save_figure(fig, out / "fig09_bode.png")


def q_filter(out: Path) -> Path:
    """Fig. 10: |Q(jω)| and |1 − Q(jω)| of (7), for the paper's K(s)."""
    controller = ControllerParams()
    w = np.geomspace(0.01, 1000.0, 800)
    q, complement = frequency.q_and_complement(controller, w)
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    ax.semilogx(w, 20.0 * np.log10(np.abs(q)), label="$|Q(j\\omega)|$")
    ax.semilogx(w, 20.0 * np.log10(np.abs(complement)), "--", label="$|1 - Q(j\\omega)|$")
    ax.axvline(1.0, color="0.6", lw=0.8)
    _finish(ax, "Fig. 10: frequency responses of $Q(s)$ and $1 - Q(s)$, (7)", "magnitude [dB]", "frequency [rad/s]")
    return save_figure(fig, out / "fig10_q_filter.png")


def paper_figures(runs: dict[str, Trajectory], out: Path, note: str = "",
                  drawn: Callable[[Path], None] = lambda path: None) -> list[Path]:
    """Every figure whose runs are in ``runs`` (Figs. 9 and 10 always; ``note`` after the titles of
    the runs' figures); ``drawn(path)`` after each (a progress bar's)."""
    figures = [lambda: bode(out), lambda: q_filter(out)]
    figures += [lambda spec=spec: panel(spec, runs, out, note) for spec in PANELS if spec.scenarios <= set(runs)]
    if all(name in runs and f"{name}_baseline" in runs for name in EXTRAS):
        figures.append(lambda: extra_nonlinearities(runs, out))
    paths = []
    for draw in figures:
        paths.append(draw())
        drawn(paths[-1])
    return paths


def sweep(rows: list[dict[str, object]], path: Path) -> Path:
    """`rig sweep`: the empirical distributions (CDFs) of ss_error and rms_model per scheme,
    over the runs that stayed bounded (how many did is in the legend)."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for ax, key in zip(axes, ("ss_error", "rms_model"), strict=True):
        for scheme in dict.fromkeys(r["scheme"] for r in rows):
            mine = [r for r in rows if r["scheme"] == scheme]
            values = np.sort([r[key] for r in mine if r["bounded"] and np.isfinite(r[key])])
            if len(values):
                ax.step(values, np.arange(1, len(values) + 1) / len(mine), where="post",
                        label=f"{scheme} ({len(values)} of {len(mine)} bounded)")
        ax.set_xscale("log")
        ax.set_ylim(0.0, 1.02)
        _finish(ax, f"plant sweep: distribution of {key}", "fraction of runs", f"{key} [rad]")
    return save_figure(fig, path)
