"""Constants of the augmented adaptive output-feedback controller (Sections III–V).

Every number printed in the paper's design example is a default here, and only here.
Every choice the paper leaves open is a named field with the reason for its default.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

DISCRETIZATIONS = ("zoh", "tustin")


def _positive(owner: str, name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
        raise ValueError(f"{owner}.{name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class ControllerParams:
    """Parameters of u = u_lc + u_dc − u_nn, eq. (15).

    Paper values (Section V):
      dt: control period [s], 1 kHz.
      c_gain, c_zero, c_pole: lead compensator C(s) = K1 (s + b1)/(s + a1) on e_d = y_d − y,
          K1 = 0.67 [V/rad], b1 = 0.1786 [1/s], a1 = 4.8 [1/s]; eq. (4).
      model_gain, model_pole: plant model (36) P_n(s) = K_n / (s (s + c)),
          K_n = 13.49 [rad/(V·s²)], c = 0.18 [1/s]; realised as A_m, b_m, c_m of (2)–(3).
      k_gain, k_zero, k_pole: RIC compensator K(s) = 29.65 (s + 0.18)/(s + 32) [V/rad] on
          e_1 = y_m − y; eq. (25).
      u_lim_hat: saturation level û_lim of the hedge estimate ĝ(u) [V]; Section III-B, = u_lim.
      observer_pole_re, observer_pole_im: the eigenvalues re ± j·im of A_m − L c_mᵀ of the
          reduced error observer (31) [1/s], −82.12 ± 82.12j (im = 0: a double real pole).
      n_hidden: hidden neurons of the single-hidden-layer NN (23).
      n_u_delays, n_y_delays: delayed u and y values in the NN input η of (22): 4 and 6.
      gamma_m, gamma_n: adaptation gains Γ_M = γ_M·I, Γ_N = γ_N·I of (32).
      sigma_mod: σ-modification constant k of (32).

    Left open by the paper (defaults and why):
      delay_samples: the delay d of (22) in periods. 10 (d = 10 ms): the six y samples then
          span 50 ms, about a fifth of the faster flexible mode's period (2π/27.7 = 0.23 s),
          enough for the delayed outputs to carry the mode's phase without aliasing it.
      sigmoid_slope: a in σ(x) = 1/(1 + e^(−a x)). 1: the NN inputs are O(1) (rad and V).
      init_weight_scale: N̂(0) entries are uniform in ±scale; M̂(0) = 0 so u_nn(0) = 0 and
          the loop starts as the RIC-augmented baseline. 0.5: large enough to break the
          neurons' symmetry, small enough that no neuron starts saturated.
      seed: seed of N̂(0), for reproducible runs.
      lyapunov_q: Q = q·I in (28). 1: the textbook choice; P then scales the teaching signal.
      discretization: how C(s) and K(s) are discretized, "zoh" (default: their step responses
          are exact at the sample times) or "tustin". The plant model (13) and the observer
          (31) are always discretized by ZOH: their inputs are held over the period, so ZOH is
          exact for them, and it leaves them without feedthrough, hence no algebraic loop.

    Switches (ablations of Fig. 13 and 14): use_dc adds u_dc, use_nn adds u_nn (and adapts
    the NN), use_hedge feeds u_h = u − ĝ(u) into the model (13). With use_dc off, K(s) still
    runs: its state is part of the NN teaching signal Ê of (32).
    """

    dt: float = 0.001
    c_gain: float = 0.67
    c_zero: float = 0.1786
    c_pole: float = 4.8
    model_gain: float = 13.49
    model_pole: float = 0.18
    k_gain: float = 29.65
    k_zero: float = 0.18
    k_pole: float = 32.0
    u_lim_hat: float = 1.2
    observer_pole_re: float = -82.12
    observer_pole_im: float = 82.12
    n_hidden: int = 20
    n_u_delays: int = 4
    n_y_delays: int = 6
    gamma_m: float = 0.5
    gamma_n: float = 0.5
    sigma_mod: float = 1.3
    delay_samples: int = 10
    sigmoid_slope: float = 1.0
    init_weight_scale: float = 0.5
    seed: int = 0
    lyapunov_q: float = 1.0
    discretization: str = "zoh"
    use_dc: bool = True
    use_nn: bool = True
    use_hedge: bool = True

    def __post_init__(self) -> None:
        owner = "ControllerParams"
        for name in ("dt", "c_gain", "c_pole", "model_gain", "k_gain", "k_pole", "u_lim_hat",
                     "gamma_m", "gamma_n", "sigma_mod", "sigmoid_slope", "lyapunov_q"):
            _positive(owner, name, getattr(self, name))
        for name in ("c_zero", "model_pole", "k_zero", "init_weight_scale"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{owner}.{name} must be a finite number >= 0, got {value!r}")
        for name in ("n_hidden", "n_u_delays", "n_y_delays", "delay_samples"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{owner}.{name} must be an integer >= 1, got {value!r}")
        if not (math.isfinite(self.observer_pole_re) and self.observer_pole_re < 0.0):
            raise ValueError(f"{owner}.observer_pole_re must be < 0 (poles in the open left half plane), "
                             f"got {self.observer_pole_re!r}")
        if not math.isfinite(self.observer_pole_im):
            raise ValueError(f"{owner}.observer_pole_im must be finite, got {self.observer_pole_im!r}")
        if self.discretization not in DISCRETIZATIONS:
            raise ValueError(f"{owner}.discretization must be one of {DISCRETIZATIONS}, got {self.discretization!r}")

    @property
    def observer_poles(self) -> tuple[complex, complex]:
        return (complex(self.observer_pole_re, self.observer_pole_im),
                complex(self.observer_pole_re, -self.observer_pole_im))

    @property
    def n_inputs(self) -> int:
        """Length of η = [1, ū_d, ȳ_d], eq. (22)."""
        return 1 + self.n_u_delays + self.n_y_delays
