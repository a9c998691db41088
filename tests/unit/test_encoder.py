"""Encoder quantization (16000 counts/rev) and seeded sensor noise."""
import math
from dataclasses import replace

import numpy as np
import pytest

from aofc_experiments import closed_loop, scenarios
from pendulum_sim.encoder import EncoderParams, measure


def test_quantization_rounds_to_whole_counts():
    p = EncoderParams(quantize=True)
    q = 2 * math.pi / 16000
    assert p.resolution == pytest.approx(q)
    for angle in (0.0, 0.4 * q, 0.6 * q, -2.5001 * q, 1.0, -3.0):
        reading = measure(p, angle)
        assert abs(reading - angle) <= q / 2 + 1e-15
        assert reading / q == pytest.approx(round(reading / q), abs=1e-9)


def test_noise_is_seeded_and_added_after_quantization():
    p = EncoderParams(quantize=True, noise_std=1e-3, seed=4)
    a, b = p.noise(1000), p.noise(1000)
    assert np.array_equal(a, b) and a.shape == (1000, 3)
    assert np.std(a) == pytest.approx(1e-3, rel=0.1)
    assert not np.array_equal(a, EncoderParams(noise_std=1e-3, seed=5).noise(1000))
    assert measure(p, 0.3 * p.resolution, 0.25) == 0.25
    assert np.all(EncoderParams().noise(10) == 0.0)


def test_a_noisy_quantized_run_is_reproducible_and_sees_its_noise():
    base = scenarios.get("proposed")
    noisy = replace(base, encoder=EncoderParams(quantize=True, noise_std=2e-4, seed=3))
    a, b = closed_loop.run(noisy, 1.0), closed_loop.run(noisy, 1.0)
    assert np.array_equal(a["y"], b["y"])
    residual = a["y"] - a["theta3"]
    assert 1e-4 < np.std(residual) < 4e-4


@pytest.mark.parametrize("kwargs, field", [(dict(counts_per_rev=0), "counts_per_rev"),
                                           (dict(noise_std=-1.0), "noise_std")])
def test_invalid_parameters_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        EncoderParams(**kwargs)


@pytest.mark.parametrize("angle, noise", [(math.nan, 0.0), (math.inf, 0.0), (0.1, math.nan)])
def test_non_finite_readings_are_refused(angle, noise):
    with pytest.raises(ValueError, match="non-finite"):
        measure(EncoderParams(quantize=True), angle, noise)
