"""The design numbers of Section V, recomputed from the controller's parameters."""
import control
import numpy as np
import pytest
from scipy.signal import lti, step as lti_step

from aofc_controller import controller as ctl, design
from aofc_controller.params import ControllerParams

P = ControllerParams()


def lti_of(ss: design.StateSpace) -> control.StateSpace:
    return control.ss(ss.A, ss.B, ss.C, ss.D)


def plant_model_lti() -> control.StateSpace:
    return lti_of(design.plant_model(P))


def dominant_pair(poles: np.ndarray) -> tuple[float, float]:
    """(ω_n, ζ) of the complex pair with the smallest |imaginary part| > 0."""
    pair = min((p for p in poles if p.imag > 1e-9), key=lambda p: abs(p))
    return abs(pair), -pair.real / abs(pair)


def test_nominal_loop_pn_c_has_wn_3_and_zeta_08():
    loop = control.feedback(plant_model_lti() * lti_of(design.lead(P.c_gain, P.c_zero, P.c_pole)))
    wn, zeta = dominant_pair(loop.poles())
    assert wn == pytest.approx(3.0, rel=0.02)
    assert zeta == pytest.approx(0.8, abs=0.02)


def test_ric_loop_pn_k_has_w_20_and_zeta_08():
    loop = control.feedback(plant_model_lti() * lti_of(design.lead(P.k_gain, P.k_zero, P.k_pole)))
    wn, zeta = dominant_pair(loop.poles())
    assert wn == pytest.approx(20.0, rel=0.01)
    assert zeta == pytest.approx(0.8, abs=0.01)


def test_q_filter_attenuates_about_20_db_near_1_rad_s():
    """Fig. 10: |1 − Q| ≈ −20 dB near ω = 1 rad/s, Q ≈ 1 below, Q rolls off above ω ≈ 20."""
    q = control.tf(*design.q_filter(P))
    one_minus_q = 1 - q
    db = 20 * np.log10(abs(one_minus_q(1j)))
    assert -24.0 < db < -18.0
    assert abs(q(0.1j)) == pytest.approx(1.0, abs=0.01)
    assert abs(q(200j)) < 0.02
    assert abs(one_minus_q(200j)) == pytest.approx(1.0, abs=0.03)


def test_observer_poles_and_gain():
    observer = design.error_observer(P)
    eig = np.sort_complex(np.linalg.eigvals(observer.A))
    assert eig == pytest.approx(np.sort_complex(np.array(P.observer_poles)), abs=1e-9)
    assert design.observer_gain(P) == pytest.approx([164.06, 13457.9], abs=0.05)  # FACTS.md


def test_lyapunov_solution_is_positive_definite_and_solves_eq28():
    a_bar, b_bar = design.error_dynamics(P)
    assert np.all(np.linalg.eigvals(a_bar).real < 0)
    # Ā has the closed-loop poles of P_n K, s² + 32 s + 400, and the cancelled pole at −0.18
    poly = np.real(np.poly(np.linalg.eigvals(a_bar)))
    assert poly == pytest.approx(np.polymul([1.0, 32.0, 13.49 * 29.65], [1.0, 0.18]), rel=1e-9)
    p = design.lyapunov_p(P)
    assert np.allclose(p, p.T)
    assert np.all(np.linalg.eigvalsh(p) > 0)
    assert np.allclose(a_bar.T @ p + p @ a_bar, -np.eye(3), atol=1e-8)
    assert b_bar.ravel() == pytest.approx([0.0, P.model_gain, 0.0])


def continuous_step(ss: design.StateSpace, t: np.ndarray) -> np.ndarray:
    _, y = lti_step(lti(ss.A, ss.B, ss.C, ss.D), T=t)
    return np.atleast_2d(y.T).T if y.ndim == 1 else y


def discrete_step(ss: design.StateSpace, n: int) -> np.ndarray:
    x = np.zeros((ss.A.shape[0], 1))
    out = []
    for _ in range(n):
        out.append((ss.C @ x + ss.D).ravel())
        x = ss.A @ x + ss.B
    return np.array(out)


LEADS = [("C(s)", lambda p: design.lead(p.c_gain, p.c_zero, p.c_pole), m) for m in ("zoh", "tustin")]
LEADS += [("K(s)", lambda p: design.lead(p.k_gain, p.k_zero, p.k_pole), m) for m in ("zoh", "tustin")]


@pytest.mark.parametrize("name, build, method", LEADS + [("model (36)", design.plant_model, "zoh")])
def test_discretized_filters_match_continuous_step_at_samples(name, build, method):
    """ZOH is exact at the sample times for a held (step) input: tolerance 1e-9 relative.
    Tustin averages over the period, so its step response leads or lags by up to half a
    sample: the error is below dt·|fastest pole| of the response's scale (3.2% for K(s)).
    (The model (13) is always ZOH; see ControllerParams.discretization.)"""
    cont = build(P)
    tolerance = 1e-9 if method == "zoh" else P.dt * np.max(np.abs(np.linalg.eigvals(cont.A)))
    n = 2000
    t = np.arange(n) * P.dt
    expected = continuous_step(cont, t)
    got = discrete_step(cont.discretize(P.dt, method), n)
    scale = np.max(np.abs(expected))
    assert np.max(np.abs(got.ravel() - expected.ravel())) <= tolerance * scale, name


def test_error_observer_discretization_is_exact_for_a_held_input():
    cont = design.error_observer(P)
    n = 300
    t = np.arange(n) * P.dt
    expected = continuous_step(cont, t)
    got = discrete_step(cont.discretize(P.dt, "zoh"), n)
    assert np.max(np.abs(got - expected.reshape(got.shape))) <= 1e-9 * np.max(np.abs(expected))


def test_controller_lead_path_reproduces_c_step_response():
    """u_lc of the real controller step, with y = 0 and y_d = 1, is C(s)'s step response."""
    controller = ctl.Controller(ControllerParams(use_dc=False, use_nn=False))
    state = controller.initial_state()
    u_lc = []
    for _ in range(1000):
        state, out = ctl.step(controller, state, 0.0, 1.0)
        u_lc.append(out.u_lc)
    t = np.arange(1000) * P.dt
    k1, b1, a1 = P.c_gain, P.c_zero, P.c_pole
    expected = k1 * (b1 / a1 + (1 - b1 / a1) * np.exp(-a1 * t))
    assert np.max(np.abs(np.array(u_lc) - expected)) < 1e-12
