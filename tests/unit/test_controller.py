"""The controller step against the paper's equations, written out independently."""
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.special import expit

from aofc_controller import controller as ctl, design
from aofc_controller.params import ControllerParams


def warmed_up(params: ControllerParams, steps: int = 400, seed: int = 1):
    """A controller state after some random-ish excitation, so that every signal is non-zero."""
    controller = ctl.Controller(params)
    state = controller.initial_state()
    rng = np.random.default_rng(seed)
    for k in range(steps):
        state, _ = ctl.step(controller, state, 0.3 * math.sin(0.01 * k) + 0.01 * rng.standard_normal(), 1.0)
    return controller, state


def test_nn_output_and_update_follow_eq23_and_eq32():
    p = ControllerParams()
    controller, state = warmed_up(p)
    y, y_d = 0.21, 1.0
    new, out = ctl.step(controller, state, y, y_d)

    # η of (22), built by hand: 1, four u's spaced d apart starting at u[k-1], six y's from y[k]
    d = p.delay_samples
    u_hist = [state.u_past[j * d] for j in range(4)]
    y_hist = [y] + [state.y_past[j * d - 1] for j in range(1, 6)]
    eta = np.array([1.0] + u_hist + y_hist)
    assert ctl.nn_input(p, state, y) == pytest.approx(eta)

    M, N = state.M, state.N
    z = N.T @ eta
    sigma = 1.0 / (1.0 + np.exp(-p.sigmoid_slope * z))
    sigma_prime = np.diag(p.sigmoid_slope * sigma * (1.0 - sigma))   # Jacobian σ̂'
    assert out.u_nn == pytest.approx(M @ sigma, rel=1e-12)             # (23)

    e_hat = np.array([*state.e_hat, state.x_dc])                       # Ê = [ê; x_dc]
    _, b_bar = design.error_dynamics(p)
    r = float((e_hat @ design.lyapunov_p(p) @ b_bar)[0])               # Êᵀ P b̄
    m_dot = -p.gamma_m * ((sigma - sigma_prime @ N.T @ eta) * r + p.sigma_mod * M)
    n_dot = -p.gamma_n * (np.outer(eta, r * (M @ sigma_prime)) + p.sigma_mod * N)
    assert new.M == pytest.approx(M + p.dt * m_dot, rel=1e-10, abs=1e-14)
    assert new.N == pytest.approx(N + p.dt * n_dot, rel=1e-10, abs=1e-14)
    assert out.u == pytest.approx(out.u_lc + out.u_dc - out.u_nn, abs=1e-15)  # (15)


def test_eta_with_u_now_solves_the_algebraic_loop_of_15_and_23():
    """nn_input_u "now": η of (22) holds this sample's u, which depends on u_nn, which depends on
    η. The solved u satisfies (15) and (23) together, to 1e-12, for weights far from the learned
    ones too: M̂ scaled up until g(u) = u + u_nn(u) − a is not monotone (u_nn's slope in u beyond −1,
    where a fixed-point iteration u ← a − u_nn(u) diverges)."""
    p = ControllerParams(nn_input_u="now")
    controller, state = warmed_up(p)
    rng = np.random.default_rng(7)
    steepest, worst, most_steps = 0.0, 0.0, 0
    for trial in range(300):
        M = rng.normal(0.0, 0.5 + trial / 10.0, p.n_hidden)
        N = rng.normal(0.0, 1.0, (p.n_inputs, p.n_hidden))
        trial_state = state._replace(M=M, N=N)
        y, a = rng.normal(0.0, 1.0), rng.normal(0.0, 3.0)
        u, eta, _, _, steps = ctl.solve_now(p, trial_state, y, a)
        assert list(eta) == list(ctl.nn_input(p, trial_state, y, u))  # η of (22) with u[k] = u
        u_nn = float(M @ (1.0 / (1.0 + np.exp(-p.sigmoid_slope * (N.T @ eta)))))  # (23), by hand
        worst = max(worst, abs(u - (a - u_nn)))  # (15) with u_lc + u_dc = a
        grid = np.linspace(a - np.abs(M).sum(), a + np.abs(M).sum(), 201)  # the bracket
        sig = expit(p.sigmoid_slope * ((N.T @ eta)[None, :] + np.outer(grid - u, N[1])))
        steepest = min(steepest, float(np.min(p.sigmoid_slope * (sig * (1 - sig) * N[1]) @ M)))
        most_steps = max(most_steps, steps)
    assert worst <= 1e-12, worst
    assert steepest < -1.0  # some trials' g'(u) < 0 within the bracket: Newton alone could leave it
    assert most_steps < ctl.NOW_ITERATIONS

    # and in a controller step: the command and the NN output are the loop's solution
    new, out = ctl.step(controller, state, 0.21, 1.0)
    eta = ctl.nn_input(p, state, 0.21, out.u)
    u_nn = float(state.M @ (1.0 / (1.0 + np.exp(-p.sigmoid_slope * (state.N.T @ eta)))))
    assert out.u_nn == pytest.approx(u_nn, abs=1e-12) and out.u == out.u_lc + out.u_dc - out.u_nn
    assert new.u_past[0] == out.u


def test_hedge_drives_the_model_with_u_lc_minus_u_h():
    """(13): ξ_m advances with u_lc − (u − ĝ(u)); without the hedge with u_lc alone."""
    for hedge in (True, False):
        p = ControllerParams(use_hedge=hedge)
        controller, state = warmed_up(p)
        new, out = ctl.step(controller, state, -2.0, 3.0)  # a large error: u saturates
        assert abs(out.u) > p.u_lim_hat
        u_h = out.u - math.copysign(p.u_lim_hat, out.u) if hedge else 0.0
        model = controller.design.model
        expected = model.A @ np.array(state.x_m) + model.B.ravel() * (out.u_lc - u_h)
        assert new.x_m == pytest.approx(expected, rel=1e-12)


def test_switches_remove_their_terms():
    for field, signal in (("use_dc", "u_dc"), ("use_nn", "u_nn")):
        p = replace(ControllerParams(), **{field: False})
        controller, state = warmed_up(p)
        _, out = ctl.step(controller, state, 0.2, 1.0)
        assert getattr(out, signal) == 0.0
    p = ControllerParams(use_nn=False)
    controller, state = warmed_up(p)
    new, _ = ctl.step(controller, state, 0.2, 1.0)
    assert np.array_equal(new.M, state.M) and np.array_equal(new.N, state.N)


@pytest.mark.parametrize("y, y_d", [(math.nan, 1.0), (0.0, math.inf), (-math.inf, 0.0)])
def test_non_finite_input_holds_the_last_command_and_the_state(y, y_d):
    controller, state = warmed_up(ControllerParams())
    new, out = ctl.step(controller, state, y, y_d)
    assert out.rejected
    assert new is state
    assert out.u == state.last.u and math.isfinite(out.u)
    assert all(math.isfinite(v) for v in (out.u, out.u_lc, out.u_dc, out.u_nn, out.y_m, out.e_1, *out.e_hat))


def test_initial_state_is_reproducible_and_starts_the_nn_at_zero():
    a = ctl.Controller(ControllerParams(seed=7)).initial_state()
    b = ctl.Controller(ControllerParams(seed=7)).initial_state()
    assert np.array_equal(a.N, b.N) and not np.array_equal(a.N, ctl.Controller().initial_state().N)
    assert np.all(a.M == 0.0)
    assert np.max(np.abs(a.N)) <= ControllerParams().init_weight_scale
    assert a.N.shape == (11, 20)


@pytest.mark.parametrize("kwargs, field", [
    (dict(gamma_m=0.0), "gamma_m"), (dict(gamma_n=-1.0), "gamma_n"), (dict(sigma_mod=0.0), "sigma_mod"),
    (dict(observer_pole_re=0.0), "observer_pole_re"), (dict(observer_pole_re=5.0), "observer_pole_re"),
    (dict(observer_pole_im=math.nan), "observer_pole_im"), (dict(dt=0.0), "dt"),
    (dict(u_lim_hat=-1.0), "u_lim_hat"), (dict(n_hidden=0), "n_hidden"), (dict(delay_samples=0), "delay_samples"),
    (dict(discretization="foh"), "discretization"), (dict(lyapunov_q2=0.0), "lyapunov_q2"),
    (dict(c_gain=math.inf), "c_gain")])
def test_invalid_parameters_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ControllerParams(**kwargs)


def test_a_k_s_that_destabilises_the_error_dynamics_is_refused():
    """Routh: s³ + 32.18 s² + (5.76 + 400) s + 400·z is unstable for z > 32.6."""
    with pytest.raises(ValueError, match="Hurwitz"):
        ctl.Controller(ControllerParams(k_zero=100.0))


@pytest.mark.parametrize("kwargs, words", [
    (dict(c_pole=0.1786), r"lead compensator, c_zero \(0.1786\) below c_pole \(0.1786\)"),  # a bare gain
    (dict(c_zero=5.0), "lead compensator"),                                                 # a lag
    (dict(u_lim_hat=0.05), r"u_lim_hat \(0.05 V\) .* must exceed the amplifier's dead zone dead_zone_hat \(0.1 V\)"),
    (dict(u_lim_hat=0.1), "must exceed the amplifier's dead zone"),
    (dict(k_zero=0.0), "Hurwitz"),                                                          # an eigenvalue at 0
])
def test_a_design_the_paper_rules_out_is_refused(kwargs, words):
    p = ControllerParams(**kwargs)  # each field is within its own range
    with pytest.raises(ValueError, match=words):
        design.check(p)
    with pytest.raises(ValueError, match=words):
        ctl.Controller(p)
    design.check(ControllerParams(u_lim_hat=0.05, dead_zone_hat=0.0))  # no dead zone: any positive limit


SLOW_CORRECTION = {"teaching": "correction", "gamma_m": 0.05, "gamma_n": 0.05}
"""teaching "correction" at the Γ it works at (docs/study.md): its teaching signal multiplies the
observer's innovation by about 1.7e4, so that on white noise of 1 rad in y the NN runs away
chaotically and rounding alone sets batch and scalar copies apart; on 0.1 rad they agree to 1e-14."""


@pytest.mark.parametrize("switches, y_noise", [
    ({}, 1.0), ({"use_dc": False}, 1.0), ({"use_nn": False}, 1.0), ({"use_hedge": False}, 1.0),
    ({"use_dc": False, "use_nn": False}, 1.0), ({"nn_input_u": "now"}, 1.0), ({"teaching": "input"}, 1.0),
    ({"modification": "e"}, 1.0), (SLOW_CORRECTION, 0.1), ({**SLOW_CORRECTION, "use_dc": False}, 0.1)])
def test_the_batch_controller_equals_the_scalar_one(switches, y_noise):
    """BatchController is step() on arrays: three copies fed different signals (large enough
    to saturate the hedge) give, copy by copy, the scalar controller's outputs."""
    from aofc_controller.batch import BatchController

    ctrl = ctl.Controller(ControllerParams(**switches))
    rng = np.random.default_rng(5)
    y, y_d = rng.normal(0.0, y_noise, (300, 3)), np.repeat(rng.choice([-3.0, 3.0], 300)[:, None], 3, axis=1)
    batch = BatchController([ctrl] * 3)
    states = [ctrl.initial_state()] * 3
    worst = 0.0
    for k in range(300):
        together = batch.step(y[k], y_d[k])
        for i in range(3):
            states[i], alone = ctl.step(ctrl, states[i], float(y[k, i]), float(y_d[k, i]))
            mine = (together.u[i], together.u_lc[i], together.u_dc[i], together.u_nn[i], together.y_m[i],
                    together.e_hat1[i], together.e_hat2[i])
            theirs = (alone.u, alone.u_lc, alone.u_dc, alone.u_nn, alone.y_m, *alone.e_hat)
            worst = max(worst, max(abs(a - b) for a, b in zip(mine, theirs, strict=True)))
    assert worst <= 1e-9


def _error_and_observer(p: ControllerParams, w: np.ndarray, known: np.ndarray, full: bool = False
                        ) -> tuple[np.ndarray, np.ndarray]:
    """e_1 (all of e if ``full``) of (16) driven by the input w (held over each period, which the ZOH
    model is exact for), and ê of the controller's observer given ``known`` (teaching "input"'s input)."""
    d = design.Design.from_params(p)
    e, e_hat, es, e_hats = np.zeros(2), np.zeros(2), [], []
    for w_k, known_k in zip(w, known, strict=True):
        es.append(e.copy())
        e_hats.append(e_hat.copy())
        inputs = np.array([e[0], known_k]) if d.observer.B.shape[1] > 1 else np.array([e[0]])
        e, e_hat = d.model.A @ e + d.model.B[:, 0] * w_k, d.observer.A @ e_hat + d.observer.B @ inputs
    es = np.array(es)
    return (es if full else es[:, 0]), np.array(e_hats)


def test_the_correction_term_reads_the_input_that_the_observer_31_drops():
    """teaching "correction": ŵ of design.input_estimate, from the observer's correction term,
    estimates the input w of (16) that (31) leaves out: a constant w exactly once the observer has
    settled (4e-4 measured), w = sin(t) within 3% rms (its lag, about 13 ms; the continuous
    reading b_mᵀ L (e_1 − ê_1)/(b_mᵀ b_m) is off by 780% there: e_2 grows to 27 rad/s)."""
    p = ControllerParams(teaching="correction")
    t = np.arange(20000) * p.dt
    settled = t > 1.0
    g_w, g_1, g_2 = design.input_estimate(p)
    for w, within in ((np.full_like(t, 0.3), 1e-3), (np.sin(t), 0.03)):
        e_1, e_hat = _error_and_observer(p, w, np.zeros_like(w))
        estimate = g_w * (e_1 - e_hat[:, 0]) - g_1 * e_hat[:, 0] - g_2 * e_hat[:, 1]
        assert np.sqrt(np.mean((estimate - w)[settled] ** 2)) <= within * np.sqrt(np.mean(w[settled] ** 2))


def test_the_observer_with_the_input_term_lags_less():
    """teaching "input": with the whole input of (16) known, the observer's rate error is a small
    fraction of (31)'s (0.0126 against 0.175 rad/s measured for w = sin(3 t) over 5 s; it is not 0,
    as e_1 is held over each period, which the model's ZOH does not assume of w)."""
    w = np.sin(np.arange(5000) * 1e-3 * 3.0)
    errors = []
    for teaching in ("input", "printed"):
        p = ControllerParams(teaching=teaching)
        e, e_hat = _error_and_observer(p, w, w, full=True)
        errors.append(np.max(np.abs(e[:, 1] - e_hat[:, 1])))
    assert errors[0] <= 0.1 * errors[1]


def test_for_a_constant_disturbance_the_correction_teaching_signal_is_the_printed_one():
    """At rest under a constant d_eq, (26) with the observer (31) settles with e_2 = 0, u_dc = −d_eq
    and ê = e, so that d̂_eq = d_eq and −κ d̂_eq = Êᵀ P b̄: κ of design.teaching_gain has the right size
    and sign (positive: u_nn then grows toward Φ)."""
    p = ControllerParams()
    a_bar, b_bar = design.error_dynamics(p)
    d_eq = 0.3
    e_state = np.linalg.solve(a_bar, b_bar[:, 0] * d_eq)  # Ė = Ā E − b̄ d_eq = 0
    k = design.lead(p.k_gain, p.k_zero, p.k_pole)
    u_dc = float(k.C[0, 0] * e_state[2] + k.D[0, 0] * e_state[0])
    kappa = design.teaching_gain(p)
    assert kappa > 0.0
    assert u_dc == pytest.approx(-d_eq, rel=1e-9)
    printed = float(e_state @ design.lyapunov_p(p) @ b_bar[:, 0])
    assert kappa * u_dc == pytest.approx(printed, rel=1e-9)  # ê = e: the correction term is 0
