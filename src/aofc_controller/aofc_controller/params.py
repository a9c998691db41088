"""Constants of the augmented adaptive output-feedback controller (Sections III–V).

Every number printed in the paper's design example is a default here, and only here.
Every choice the paper leaves open is a named field with the reason for its default.
"""
from __future__ import annotations

from dataclasses import dataclass

from rig_common.schema import param, parameter_set

DISCRETIZATIONS = ("zoh", "tustin")
NN_INPUT_U = ("previous", "now")
TEACHING = ("printed", "input", "correction")
MODIFICATIONS = ("sigma", "e")


STRUCTURE = "sets the controller's structure or initial state: fixed once running"


@dataclass(frozen=True)
@parameter_set
class ControllerParams:
    """Parameters of u = u_lc + u_dc − u_nn, eq. (15). Every number printed in Section V is a
    default here; the plant model (36) is realised as A_m, b_m, c_m of (2)–(3).

    Left open by the paper, the defaults and why:
      delay_samples = 10 (d = 10 ms): the six y samples of η span 50 ms, about a fifth of the
          faster flexible mode's period (2π/27.7 = 0.23 s), enough for the delayed outputs to
          carry the mode's phase without aliasing it.
      sigmoid_slope = 1: the NN inputs are O(1) (rad and V).
      init_weight_scale = 0.5, N̂(0) uniform in ±scale and M̂(0) = 0, so that u_nn(0) = 0 and
          the loop starts as the RIC-augmented baseline: large enough to break the neurons'
          symmetry, small enough that no neuron starts saturated.
      seed = 0: N̂(0) is reproducible.
      lyapunov_q1 = lyapunov_q2 = lyapunov_q3 = 1, Q = diag(q1, q2, q3) = I in (28): the
          textbook choice; P, hence the teaching signal Êᵀ P b̄ of (32), scales with Q and its
          direction in (e_1, e_2, x_dc) follows Q's ratios (`rig study` measures what other Q do).
      discretization = "zoh" for C(s) and K(s): their step responses are then exact at the
          sample times ("tustin" is the alternative). The plant model (13) and the observer
          (31) are always discretized by ZOH: their inputs are held over the period, so ZOH is
          exact for them, and it leaves them without feedthrough, hence no algebraic loop.
      nn_input_u = "previous": η of (22) holds u[k−1], u[k−1−d], ... where (22) prints u(t),
          u(t−d), ...: with u(t) itself, u_nn depends on u and u on u_nn, an algebraic loop of
          (15), (22) and (23) that "now" solves each sample (controller.solve_now). "previous"
          stays the default: under "now" every firm number of `rig paper` moves by far more than
          its spread under rounding (large_no_ch's rms_phi_err by 14%; docs/model.md).

    Departures from the printed design, for `rig study --space departures` (the defaults are the paper's):
      teaching = "printed": Ê of (31), the observer without an input term, as printed. "input":
          the observer with the known part of (16)'s input, ê' = A_m ê + b_m (u_nn − u_dc) + L (e_1 − ê_1).
          "correction": Êᵀ P b̄ replaced by −κ d̂_eq, with d̂_eq = −u_dc − ŵ the equivalent disturbance
          (24) and ŵ the input of (16) read from the observer's correction term (design.input_estimate),
          κ = −b̄ᵀ P Ā⁻¹ b̄ (design.teaching_gain), so that for a slow d_eq both signals agree.
      modification = "sigma": the σ-modification k M̂, k N̂ of (32) as printed; "e": e-modification,
          k |Êᵀ P b̄| M̂ and k |Êᵀ P b̄| N̂, a leak that vanishes with the teaching signal.

    Rules across fields that the paper implies (a lead C(s), u_lim_hat above the dead zone, a
    Hurwitz Ā of (27)) are aofc_controller.design.check, applied whenever a design is made.

    Switches (ablations of Fig. 13 and 14): with use_dc off, K(s) still runs: its state is part
    of the NN teaching signal Ê of (32).
    """

    dt: float = param(0.001, "control period (the paper's 1 kHz)", "s", ge=1e-5, le=1.0, read_only=True)
    c_gain: float = param(0.67, "K1 of the lead compensator C(s) = K1 (s + b1)/(s + a1) on e_d = y_d - y, eq. (4)",
                          "V/rad", gt=0.0)
    c_zero: float = param(0.1786, "b1 of C(s)", "1/s", ge=0.0)
    c_pole: float = param(4.8, "a1 of C(s)", "1/s", gt=0.0)
    model_gain: float = param(13.49, "K_n of the plant model (36) P_n(s) = K_n/(s (s + c))", "rad/(V s^2)", gt=0.0)
    model_pole: float = param(0.18, "c of the plant model (36)", "1/s", ge=0.0)
    k_gain: float = param(29.65, "gain k of the RIC compensator K(s) = k (s + z)/(s + p) on e_1 = y_m - y, "
                          "eq. (25)", "V/rad", gt=0.0)
    k_zero: float = param(0.18, "zero z of K(s)", "1/s", ge=0.0)
    k_pole: float = param(32.0, "pole p of K(s)", "1/s", gt=0.0)
    u_lim_hat: float = param(1.2, "saturation level u_lim_hat of the hedge estimate g_hat(u), Section III-B "
                             "(= u_lim)", "V", gt=0.0)
    dead_zone_hat: float = param(0.1, "the amplifier's dead-zone half-width u_d as the controller takes it (Fig. 8: "
                                 "0.1); g_hat(u) leaves the dead zone out (Section V): only u_lim_hat must exceed it",
                                 "V", ge=0.0)
    observer_pole_re: float = param(-82.12, "real part of the error-observer poles, eigenvalues of A_m - L c_m^T "
                                    "of (31)", "1/s", lt=0.0)
    observer_pole_im: float = param(82.12, "imaginary part of the error-observer poles (0: a double real pole)",
                                    "1/s")
    n_hidden: int = param(20, f"hidden neurons of the single-hidden-layer NN (23); {STRUCTURE}", ge=1, le=1000,
                          read_only=True)
    n_u_delays: int = param(4, f"delayed u values in the NN input eta (22); {STRUCTURE}", ge=1, le=100,
                            read_only=True)
    n_y_delays: int = param(6, f"delayed y values in the NN input eta (22); {STRUCTURE}", ge=1, le=100,
                            read_only=True)
    gamma_m: float = param(0.5, "adaptation gain Gamma_M = gamma_m I of (32)", gt=0.0)
    gamma_n: float = param(0.5, "adaptation gain Gamma_N = gamma_n I of (32)", gt=0.0)
    sigma_mod: float = param(1.3, "sigma-modification constant k of (32)", gt=0.0)
    delay_samples: int = param(10, f"NN input delay d of (22) in samples (open in the paper); {STRUCTURE}",
                               ge=1, le=10000, read_only=True)
    sigmoid_slope: float = param(1.0, "slope a of the sigmoid 1/(1 + exp(-a x)) (open in the paper)", gt=0.0)
    init_weight_scale: float = param(0.5, f"N_hat(0) uniform in +-scale (open in the paper); {STRUCTURE}",
                                     ge=0.0, read_only=True)
    seed: int = param(0, f"seed of N_hat(0); {STRUCTURE}", ge=0, read_only=True)
    lyapunov_q1: float = param(1.0, "q1 of Q = diag(q1, q2, q3) in the Lyapunov equation (28), the weight of e_1 "
                               "(open in the paper)", gt=0.0)
    lyapunov_q2: float = param(1.0, "q2 of Q in (28), the weight of e_2 = d e_1/dt (open in the paper)", gt=0.0)
    lyapunov_q3: float = param(1.0, "q3 of Q in (28), the weight of the K(s) state x_dc (open in the paper)", gt=0.0)
    discretization: str = param("zoh", "discretization of C(s) and K(s) (open in the paper)",
                                choices=DISCRETIZATIONS, read_only=True)
    nn_input_u: str = param("previous", "the u that eta (22) holds first: previous (u[k-1], a sample late) or now "
                            "(u[k] as (22) prints it, the algebraic loop of (15), (22)-(23) solved each sample); "
                            f"{STRUCTURE}", choices=NN_INPUT_U, read_only=True)
    teaching: str = param("printed", "the NN's teaching signal: printed (E_hat of the observer (31)), input (the "
                          "observer with the known input u_nn - u_dc of (16)) or correction (d_eq of (24) from the "
                          f"observer's correction term, a departure); {STRUCTURE}", choices=TEACHING, read_only=True)
    modification: str = param("sigma", "the leak of (32): sigma (k M_hat, k N_hat, as printed) or e (e-modification, "
                              f"k |E_hat^T P b_bar| M_hat, a departure); {STRUCTURE}", choices=MODIFICATIONS,
                              read_only=True)
    use_dc: bool = param(True, "add u_dc, the RIC output (off: Fig. 13b)")
    use_nn: bool = param(True, "add u_nn and adapt the NN (off: Fig. 13a)")
    use_hedge: bool = param(True, "feed u_h = u - g_hat(u) into the model (13) (off: Fig. 14a)")

    @property
    def observer_poles(self) -> tuple[complex, complex]:
        return (complex(self.observer_pole_re, self.observer_pole_im),
                complex(self.observer_pole_re, -self.observer_pole_im))

    @property
    def lyapunov_q(self) -> tuple[float, float, float]:
        """The diagonal of Q in (28), for E = [e_1, e_2, x_dc]."""
        return (self.lyapunov_q1, self.lyapunov_q2, self.lyapunov_q3)

    @property
    def n_inputs(self) -> int:
        """Length of η = [1, ū_d, ȳ_d], eq. (22)."""
        return 1 + self.n_u_delays + self.n_y_delays
