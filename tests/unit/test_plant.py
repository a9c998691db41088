"""The pendulum of eq. (33)-(34) against the paper's own transfer function (35)."""
from dataclasses import replace

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from aofc_controller.params import ControllerParams
from aofc_experiments import closed_loop, scenarios
from aofc_experiments.analysis import modelling_error
from pendulum_sim import plant
from pendulum_sim.plant import EQ35, J_PRINTED, PendulumParams, PendulumState

PAPER_GAIN, PAPER_C, PAPER_ZEROS, PAPER_POLES = EQ35.gain, EQ35.pole, EQ35.zeros, EQ35.poles
TOLERANCE = 0.10  # FACTS.md: the modes of (33) sit ~7% below those printed in (35)


def paper_tf() -> control.TransferFunction:
    return control.tf(*EQ35.polynomials())


def linear_rig(params: PendulumParams | None = None) -> control.StateSpace:
    params = PendulumParams() if params is None else params
    return control.ss(*params.linearization(), 0.0)


def oscillatory_frequencies(roots: np.ndarray) -> list[float]:
    return sorted(abs(r) for r in roots if r.imag > 1e-6)


def relative(ours: float, paper: float) -> float:
    return abs(ours - paper) / abs(paper)


def test_linearized_plant_matches_eq35_within_ten_percent(capsys):
    rig = linear_rig()
    poles, zeros = rig.poles(), rig.zeros()
    real_poles = sorted((p.real for p in poles if abs(p.imag) < 1e-9), reverse=True)
    gain = float(control.ss2tf(rig).num[0][0][-5])  # leading numerator coefficient (relative degree 2)
    rows = [("K_a", gain, PAPER_GAIN), ("c", -real_poles[1], PAPER_C)]
    rows += [(f"w_p{i + 1}", ours, w) for i, (ours, (_, w)) in
             enumerate(zip(oscillatory_frequencies(poles), PAPER_POLES, strict=True))]
    rows += [(f"w_z{i + 1}", ours, w) for i, (ours, (_, w)) in
             enumerate(zip(oscillatory_frequencies(zeros), PAPER_ZEROS, strict=True))]
    with capsys.disabled():
        print("\nlinearized (33) vs (35):")
        for name, ours, paper in rows:
            print(f"  {name:5s} ours {ours:9.4f}  paper {paper:9.4f}  diff {100 * (ours - paper) / paper:+6.2f}%")
    assert abs(real_poles[0]) < 1e-9, "free integrator (rigid-body mode)"
    assert len(oscillatory_frequencies(poles)) == 2 and len(oscillatory_frequencies(zeros)) == 2
    for name, ours, paper in rows:
        assert relative(ours, paper) < TOLERANCE, name
    # the same structure, the same side of the error: all four modes are low, by 6-8%
    assert all(0.90 < ours / paper < 0.94 for name, ours, paper in rows if name.startswith("w"))


def test_low_frequency_response_matches_eq35():
    rig, paper = linear_rig(), paper_tf()
    for w in (0.3, 1.0, 3.0):
        assert relative(abs(rig(1j * w)), abs(paper(1j * w))) < 0.05, w


def test_printed_inertia_puts_the_modes_far_from_eq35():
    """FACTS.md: with J = 0.103 the modes fall to 4.7 and 8.1 rad/s."""
    printed = PendulumParams.as_printed()
    assert printed.J1 == printed.J2 == printed.J3 == J_PRINTED
    modes = oscillatory_frequencies(linear_rig(printed).poles())
    assert modes == pytest.approx([4.69, 8.12], abs=0.02)
    assert all(relative(m, w) > 0.5 for m, (_, w) in zip(modes, PAPER_POLES, strict=True))


@pytest.mark.parametrize("rate", [-3.0, -0.2, -2e-4, 5e-5, 1e-3, 0.5, 4.0])
def test_lugre_steady_state_is_half_the_printed_level(rate):
    """With σ_f ≠ σ0 as printed, the friction at constant rate settles to (σ0/σ_f) G(v) sgn(v) + σ2 v."""
    p = PendulumParams()
    g = p.T_c + (p.T_s - p.T_c) * np.exp(-(rate / p.v_s) ** 2)

    def bristle(_, z):
        return [rate - p.sigma_f * abs(rate) * z[0] / g]

    settle = 20.0 / (p.sigma_f * abs(rate) / g)  # twenty time constants of the bristle dynamics
    z_end = solve_ivp(bristle, (0.0, settle), [0.0], rtol=1e-10, atol=1e-14).y[0, -1]
    expected = p.sigma_0 / p.sigma_f * g * np.sign(rate) + p.sigma_2 * rate
    assert p.friction(rate, z_end)[1] == pytest.approx(expected, rel=1e-6)
    assert plant.steady_friction(p, rate) == pytest.approx(expected, rel=1e-12)
    assert abs(plant.steady_friction(p, 10.0) - 0.5 * p.T_c - p.sigma_2 * 10.0) < 1e-12


def test_step_matches_an_accurate_ode_solution():
    """One RK4 period against scipy's adaptive solver on the same right-hand side."""
    p = PendulumParams()
    x0 = PendulumState(0.1, -0.05, 0.2, 0.3, -0.4, 1.5, 0.001, -0.002, 0.01)

    def rhs(_, x):
        return p.derivative(*x, p.K_vt * 0.8)

    exact = solve_ivp(rhs, (0.0, p.dt), list(x0), method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
    assert np.max(np.abs(np.array(plant.step(p, x0, 0.8)) - exact)) < 1e-9


def test_integration_step_is_converged():
    """Halving the plant step changes θ3 by < 1e-6 rad over 5 s of the proposed scheme."""
    base = scenarios.get("proposed")
    n = base.plant.substeps
    runs = [closed_loop.run(replace(base, plant=replace(base.plant, substeps=s)), 5.0)["theta3"]
            for s in (n, 2 * n)]
    assert np.max(np.abs(runs[0] - runs[1])) < 1e-6


def test_modelling_error_is_zero_when_the_rig_is_its_model():
    """Φ of (37) vanishes for a state and input on which (33) behaves as K_n/(s(s+c))."""
    p = PendulumParams(lugre=False)
    model = ControllerParams(model_gain=p.K_vt / p.J3, model_pole=p.sigma_2 / p.J3)
    x = PendulumState(th1=0.3, th2=0.3, th3=0.3, w3=2.0)  # shafts relaxed: no spring torque
    assert modelling_error(p, model, x, 0.7, 0.7) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("u", [0.4, -2.0])
def test_modelling_error_is_the_plant_s_own_acceleration_against_the_model(u):
    """With LuGre on, Φ·K_n is what (33) accelerates disk 3 by beyond the model (36) and ĝ(u):
    θ̈3 from the plant's derivative = K_n·(Φ + ĝ(u)) − c·θ̇3, for the same friction (34)."""
    p, model = PendulumParams(), ControllerParams()
    x = PendulumState(0.1, -0.05, 0.2, 0.3, -0.4, 1.5, 0.001, -0.002, 0.01)
    g = 0.9 * u
    accel = p.derivative(*x, p.K_vt * g)[5]
    g_hat = max(-model.u_lim_hat, min(model.u_lim_hat, u))
    expected = (accel + model.model_pole * x.w3) / model.model_gain - g_hat
    assert modelling_error(p, model, x, g, u) == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert p.friction(x.w3, x.z3)[1] != p.sigma_2 * x.w3  # the bristle term matters here


@pytest.mark.parametrize("field", ["J1", "J3", "K", "K_vt", "dt", "sigma_f"])
def test_non_positive_constants_are_refused(field):
    with pytest.raises(ValueError, match=field):
        PendulumParams(**{field: 0.0})
    with pytest.raises(ValueError, match=field):
        PendulumParams(**{field: float("nan")})


def test_substeps_must_be_a_positive_integer():
    with pytest.raises(ValueError, match="substeps"):
        PendulumParams(substeps=0)


@pytest.mark.parametrize("voltage", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_voltage_never_produces_nan(voltage):
    p = PendulumParams()
    x = PendulumState(w3=0.5)
    out = plant.step(p, x, voltage)
    assert np.all(np.isfinite(out))
    assert out == plant.step(p, x, 0.0)


def test_piecewise_constant_input_matches_an_independent_integration():
    """The realtime plant's integration: a voltage held from each moment it changes (not on the
    sample grid), against scipy's adaptive solver on the same piecewise-constant input."""
    p = PendulumParams()
    changes = [(0.0, 0.0), (0.00037, 0.9), (0.00141, -0.3), (0.00199, 1.2), (0.00652, 0.0), (0.0071, 0.5)]
    end = 0.012
    x = x0 = PendulumState(0.1, -0.05, 0.2, 0.3, -0.4, 1.5, 0.001, -0.002, 0.01)
    for (t, volts), (t_next, _) in zip(changes, changes[1:] + [(end, None)], strict=True):
        x = plant.advance(p, x, volts, t_next - t)
    exact = np.array(x0, dtype=float)
    for (t, volts), (t_next, _) in zip(changes, changes[1:] + [(end, None)], strict=True):
        exact = solve_ivp(lambda _, s, v=volts: p.derivative(*s, p.K_vt * v), (t, t_next), exact,
                          method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
    error = np.abs(np.array(x) - exact)
    # RK4 at h <= 0.5 ms through the LuGre zero crossings (disk 1 reverses here): 12 on-grid
    # `step`s of this state at 0.5 V err by 7e-7 rad/s in the rates and 6e-9 rad in the angles
    assert np.max(error[3:]) < 1e-6 and np.max(error[:3]) < 1e-8
    assert plant.advance(p, x0, 0.8, 0.0) == x0
    assert plant.advance(p, x0, 0.8, p.dt) == plant.step(p, x0, 0.8)  # on the grid: the lockstep step exactly


def test_the_plant_pickles_after_use_and_steps_the_same_in_the_copy():
    """`rig paper` checks each run's firmness in a worker process: a scenario goes there pickled,
    after its plant has made (and cached) its friction and derivative closures, which do not pickle."""
    import pickle

    p = PendulumParams()
    x = plant.step(p, PendulumState(0.1, 0.0, 0.2, 0.3, 0.0, 1.5, 0.0, 0.0, 0.0), 0.8)  # caches the closures
    copy = pickle.loads(pickle.dumps(p))
    assert copy == p and plant.step(copy, x, 0.5) == plant.step(p, x, 0.5)
