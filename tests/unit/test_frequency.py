"""Figs. 9 and 10: the frequency responses, and the emulated rig measured against its equations."""
import numpy as np
import pytest

from aofc_controller.params import ControllerParams
from aofc_experiments import frequency
from pendulum_sim.actuator import ActuatorParams
from pendulum_sim.plant import PendulumParams

DT = 0.001


@pytest.fixture(scope="module")
def measured_linear():
    return frequency.measure(PendulumParams(lugre=False), ActuatorParams())


def test_the_rig_without_friction_measures_as_its_linearization(measured_linear):
    """A sampled, zero-order-held plant answers as the continuous one delayed by half a sample
    (e^{-jω dt/2}); what is left is RK4 error and the leakage of the decayed transient."""
    w, measured = measured_linear
    expected = frequency.linearized(PendulumParams(), w) * np.exp(-0.5j * w * DT)
    error = np.abs(measured / expected - 1.0)
    print(f"\nmeasured vs linearized: worst relative error {error.max():.2e} at {w[error.argmax()]:.2f} rad/s")
    assert error.max() < 3e-3  # measured 1.4e-3, at the anti-resonance of 9.1 rad/s where |H| is -44 dB
    assert np.median(error) < 1e-4


def test_the_excitation_spans_both_flexible_modes_inside_the_saturation():
    e = frequency.Excitation()
    w = e.harmonics() * e.base_frequency
    assert w[0] <= 0.5 and w[-1] >= 2.5 * 27.7
    assert np.max(np.abs(e.signal())) == pytest.approx(e.amplitude) and e.amplitude < ActuatorParams().u_lim


def test_friction_matters_at_low_frequency_and_inertia_dominates_at_high():
    w, with_friction = frequency.measure(PendulumParams(), ActuatorParams())
    linear = frequency.linearized(PendulumParams(), w)
    gap_db = 20 * np.log10(np.abs(with_friction) / np.abs(linear))
    assert gap_db[0] < -6.0  # the friction (34) holds the disks back at 0.5 rad/s
    assert np.all(np.abs(gap_db[w > 40.0]) < 1.0)  # above 40 rad/s only the inertia of disk 3 counts


def test_the_models_agree_at_low_frequency_as_fig9_shows():
    w = np.array([0.3, 0.5, 1.0])
    model = frequency.plant_model(ControllerParams(), w)
    for other in (frequency.eq35(w), frequency.linearized(PendulumParams(), w)):
        assert np.all(np.abs(20 * np.log10(np.abs(other / model))) < 1.0)


def test_q_filter_gives_a_20_db_decrease_around_1_rad_s():
    """Fig. 10: "K(s) is designed so that 20db gain decrease is achieved around ω = 1 rad/s"."""
    q, complement = frequency.q_and_complement(ControllerParams(), np.array([1.0, 1000.0]))
    assert -25.0 < 20 * np.log10(abs(complement[0])) < -17.0
    assert abs(q[0]) == pytest.approx(1.0, abs=0.1) and abs(q[1]) < 0.1
    assert np.allclose(q + complement, 1.0)
