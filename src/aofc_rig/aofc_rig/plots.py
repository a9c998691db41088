"""Figures of a run (matplotlib, no display needed)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .closed_loop import Trajectory  # noqa: E402


def outputs(traj: Trajectory, path: Path) -> Path:
    """y_d, y and y_m against time, as in Fig. 11(b); returns the path written."""
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    t = traj["t"]
    ax.plot(t, traj["y_d"], color="0.5", lw=1.0, label="$y_d$ (reference)")
    ax.plot(t, traj["y_m"], "--", lw=1.2, label="$y_m$ (hedged plant model)")
    ax.plot(t, traj["y"], lw=1.2, label=r"$y = \theta_3$ (rig)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("angle [rad]")
    ax.set_title(f"{traj.scenario.name}: {traj.scenario.description}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", framealpha=0.9)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
