"""aofc_experiments.findings: the three measurements behind the study, against what the equations say."""
import math

import numpy as np
import pytest

from aofc_controller.design import error_dynamics, plant_model
from aofc_controller.params import ControllerParams
from aofc_experiments import findings
from aofc_experiments.readings import Reading
from pendulum_sim.plant import J_IMPLIED, J_PRINTED, PendulumParams


@pytest.fixture(scope="module")
def decay():
    return findings.nn_decay()


def test_the_nn_input_weights_decay_at_the_sigma_modification_rate(decay):
    """(32) without the teaching term: Ṅ = −Γ_N k N̂; the teaching term is small while M̂ is."""
    p = ControllerParams()
    assert decay.pole == pytest.approx(p.gamma_m * p.sigma_mod)
    assert decay.gain == pytest.approx(p.gamma_m * p.n_hidden / 4)
    at_5s = int(np.searchsorted(decay.t, 5.0))
    assert decay.n_ratio[at_5s] == pytest.approx(math.exp(-p.gamma_n * p.sigma_mod * 5.0), rel=0.05)
    assert decay.n_ratio[-1] < 1e-3  # what is left is the teaching term's forcing


def test_the_settled_nn_is_one_leaky_integrator_of_the_teaching_signal(decay):
    """σ(N̂ᵀη) = ½ once N̂ ≈ 0: u_nn follows −(Γ_M n/4)/(s + Γ_M k) of r to within 1% rms."""
    assert decay.rms_u_nn > 0.1  # u_nn does work: a tenth of a volt rms or more
    assert decay.rms_difference < 0.01 * decay.rms_u_nn


def test_the_linear_sketch_falls_apart_into_its_blocks_without_the_nn():
    """With Γ_M → 0 the NN row decouples: the poles are Ā's of (27) (with u_dc) or A_m's and
    K(s)'s (without), the observer's, and 0 (without u_dc a double 0 with A_m's, which the
    residual coupling splits by about its square root, 3e-5)."""
    p = ControllerParams(gamma_m=1e-12)
    observer = list(p.observer_poles)
    for use_dc, error in ((True, list(np.linalg.eigvals(error_dynamics(p)[0]))),
                          (False, [*np.linalg.eigvals(plant_model(p).A), -p.k_pole])):
        got = np.sort_complex(np.linalg.eigvals(findings.linear_loop(ControllerParams(gamma_m=1e-12, use_dc=use_dc))))
        want = np.sort_complex(np.array([*error, *observer, 0.0]))
        assert np.allclose(got, want, atol=1e-4), (use_dc, got, want)


def test_without_u_dc_the_default_loop_is_linearly_unstable_and_with_it_stable():
    assert max(findings.sketch_poles(Reading()).real) > 0.5
    assert max(findings.sketch_poles(Reading(), use_dc=True).real) < -0.5


@pytest.mark.parametrize("J, holds", [(J_IMPLIED, False), (J_PRINTED, True)])
def test_condition_18_20_against_the_closed_form(J, holds):
    """Outside dead zone and saturation, (37) gives ∂φ/∂u = K_vt/(J K_n) − 1 and (33) ∂θ̈3/∂u = K_vt/J."""
    c, p = findings.condition(J), PendulumParams()
    assert c.dphi_du == pytest.approx(p.K_vt / (J * ControllerParams().model_gain) - 1.0, rel=1e-6)
    assert c.dxr_du == pytest.approx(p.K_vt / J, rel=1e-6)
    assert c.holds_18 is holds and c.holds_20 is holds


def test_the_collapsed_nn_is_the_filter_the_controller_s_matrices_predict(decay):
    """Finding 4 (Fig. 12b): from 20 s on, when N̂ ≈ 0, u_nn/Φ of the run equals T(z) of
    nn_filter.collapsed_filter at the square wave's harmonics, 1.26 to 39 rad/s. Measured: within
    1.7% in magnitude and 1° in phase; what is left is (16) itself, a continuous-time identity that
    the ZOH model of the error holds to only about this much (the plant's Φ is not held over a period)."""
    from aofc_experiments import nn_filter

    p = ControllerParams()
    found = nn_filter.harmonics(decay.traj, findings.SETTLED_S)
    model = nn_filter.response(p, found.omega)
    assert np.all(found.phi > 0.05)  # each harmonic carries Φ: the ratio is measured, not noise
    assert np.max(np.abs(np.abs(found.measured) / np.abs(model) - 1.0)) < 0.025
    assert np.max(np.abs(np.degrees(np.angle(found.measured / model)))) < 1.5
    assert nn_filter.bandwidth(p) == pytest.approx(4.84, abs=0.05)
    assert abs(nn_filter.response(p, nn_filter.bandwidth(p))[0]) == pytest.approx(
        abs(nn_filter.response(p, 0.0)[0]) / math.sqrt(2.0), rel=1e-6)


def test_phi_lies_above_the_filter_and_the_observer_lags(decay):
    """Finding 4's other numbers on the same run: more than half of Φ's energy above 5 rad/s, a
    fifth of it within 20 ms of an edge, where Φ jumps by ∂φ/∂u of (18) times the applied voltage's
    jump; ê_2 13 ms behind e_2 (its error then falls from 19% to 1.4%)."""
    from aofc_experiments import nn_filter

    traj = decay.traj
    assert 0.5 < nn_filter.energy_above(traj) < 0.6
    assert 0.15 < nn_filter.edge_share(traj) < 0.25
    assert nn_filter.edge_slope(traj) == pytest.approx(findings.condition(J_IMPLIED).dphi_du, rel=0.03)
    lag = nn_filter.observer_lag(traj, findings.SETTLED_S)
    assert lag.lag_s == pytest.approx(0.013, abs=0.0015)
    assert lag.error > 0.15 and lag.error_shifted < 0.03


def test_each_claim_is_placed_at_the_smallest_reading_that_holds_it():
    """Finding 5: the printed values first, then an open choice (departure 0), then the smallest departure."""
    def row(departure: float, *held: str) -> dict:
        return {"departure": departure, "claims": {name: name in held for name in "abcd"}}
    named = {"default": row(0.0, "a"), "open": row(0.0, "a", "b"), "far": row(2.0, "a", "b", "c"),
             "near": row(1.0, "c")}
    assert [findings.where_it_holds(named, name) for name in "abcd"] == [
        "under the printed values", "under an open choice (`open`)",
        "only under a departure (`near`, 1 decades)", "in none of the named readings"]
