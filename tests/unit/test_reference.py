"""Reference commands: pure functions of time."""
import math

import numpy as np
import pytest

from reference_gen.reference import ReferenceParams, reference


def test_paper_square_wave_is_plus_minus_one_rad_at_0_2_hz():
    p = ReferenceParams()
    assert p.half_period == 2.5
    t = np.arange(0, 20000) / 1000.0
    y = np.array([reference(p, s) for s in t])
    assert set(np.unique(y)) == {-1.0, 1.0}
    edges = t[1:][np.diff(y) != 0]
    assert edges == pytest.approx(np.arange(1, 8) * 2.5)
    assert reference(p, 0.0) == 1.0 and reference(p, 2.4999) == 1.0 and reference(p, 2.5001) == -1.0


def test_offset_start_and_amplitude():
    p = ReferenceParams(amplitude=3.0, offset=0.5, start=1.0)
    assert reference(p, 0.99) == 0.5
    assert reference(p, 1.0) == 3.5
    assert reference(p, 3.6) == -2.5


def test_step_sine_and_chirp():
    assert reference(ReferenceParams(shape="step", amplitude=2.0), 7.0) == 2.0
    sine = ReferenceParams(shape="sine", frequency=0.5)
    assert reference(sine, 0.5) == pytest.approx(1.0)
    chirp = ReferenceParams(shape="chirp", frequency=1.0, frequency_end=3.0, chirp_duration=10.0)
    # instantaneous frequency f(t) = f0 + (f1 − f0) t / T: zero crossings get closer
    t = np.arange(0, 12000) / 1000.0
    y = np.array([reference(chirp, s) for s in t])
    crossings = t[1:][np.diff(np.sign(y)) != 0]
    spacing = np.diff(crossings)
    assert spacing[0] == pytest.approx(0.5, rel=0.05)     # half a period at 1 Hz
    assert spacing[-1] == pytest.approx(1 / 6, rel=0.05)  # half a period at 3 Hz (held after T)
    assert np.max(np.abs(y)) <= 1.0


def test_is_a_pure_function_of_time():
    p = ReferenceParams(shape="chirp")
    assert [reference(p, 1.234) for _ in range(3)] == [reference(p, 1.234)] * 3
    assert reference(p, math.nan) == p.offset


@pytest.mark.parametrize("kwargs, field", [
    (dict(shape="triangle"), "shape"), (dict(frequency=0.0), "frequency"),
    (dict(amplitude=math.nan), "amplitude"), (dict(chirp_duration=-1.0), "chirp_duration")])
def test_invalid_parameters_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ReferenceParams(**kwargs)
