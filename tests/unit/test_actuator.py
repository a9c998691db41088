"""The amplifier characteristic g(u) of Fig. 8 and the optional nonlinearities."""
import math

import numpy as np
import pytest

from pendulum_sim import actuator as act
from pendulum_sim.actuator import ActuatorParams, ActuatorState


def run(p: ActuatorParams, inputs) -> list[float]:
    state, out = ActuatorState(), []
    for u in inputs:
        state, o = act.apply(p, state, u)
        out.append(o.applied)
    return out


@pytest.mark.parametrize("u, expected", [
    (0.0, 0.0), (0.05, 0.0), (-0.1, 0.0), (0.1000001, 1e-7), (0.5, 0.4), (-0.5, -0.4),
    (1.3, 1.2), (1.29, 1.19), (5.0, 1.2), (-5.0, -1.2)])
def test_dead_zone_then_saturation(u, expected):
    _, out = act.apply(ActuatorParams(), ActuatorState(), u)
    assert out.applied == pytest.approx(expected, abs=1e-12)
    assert not out.rejected


def test_hedge_estimate_is_saturation_only():
    assert [act.saturation(u, 1.2) for u in (-3.0, -1.2, 0.05, 1.0, 2.0)] == [-1.2, -1.2, 0.05, 1.0, 1.2]


@pytest.mark.parametrize("u", [float("nan"), float("inf"), -float("inf")])
@pytest.mark.parametrize("params", [ActuatorParams(), ActuatorParams(backlash=0.05, rate_limit=10.0, hysteresis=0.2)])
def test_non_finite_command_gives_zero_and_a_flag(u, params):
    state = ActuatorState(slewed=0.4, backlash_out=0.3, plays=(0.3,) * params.hysteresis_plays)
    new_state, out = act.apply(params, state, u)
    assert out == act.ActuatorOutput(0.0, True)
    assert new_state == state


def test_rate_limit_slews_at_the_set_rate():
    p = ActuatorParams(dead_zone=0.0, rate_limit=100.0)  # 0.1 V per 1 ms sample
    out = run(p, [1.0] * 15)
    assert out[:3] == pytest.approx([0.1, 0.2, 0.3])
    assert out[-1] == pytest.approx(1.0)


def test_backlash_holds_through_the_reversal_band():
    p = ActuatorParams(dead_zone=0.0, backlash=0.1)
    up = np.linspace(0.0, 1.0, 11)
    down = np.linspace(1.0, 0.0, 11)
    out = run(p, [*up, *down])
    assert out[10] == pytest.approx(0.9)          # lags the rising input by the half-width
    assert out[11:14] == pytest.approx([0.9] * 3)  # input reverses 1.0 → 0.8 across the 0.2 V band: held
    assert out[14] == pytest.approx(0.8)          # 0.7 + 0.1: the play is taken up, follows again


def test_hysteresis_loop_has_unit_slope_far_from_reversal_and_encloses_area():
    p = ActuatorParams(dead_zone=0.0, hysteresis=0.2, hysteresis_plays=5)
    u = 0.8 * np.sin(np.linspace(0.0, 4.0 * np.pi, 4001))
    g = np.array(run(p, u))
    second = slice(2001, 4001)  # the second cycle is on the steady loop
    up = np.gradient(u[second]) > 0
    area = abs(np.trapezoid(g[second], u[second]))
    assert area > 0.05                                           # a loop, not a curve
    mid = 2000                                                    # rising through zero, 0.8 V past the minimum
    assert (g[mid + 1] - g[mid]) / (u[mid + 1] - u[mid]) == pytest.approx(1.0, abs=1e-6)
    assert up.any() and (~up).any()
    assert np.max(np.abs(g - u)) <= 0.2 * (p.hysteresis_plays + 1) / (2 * p.hysteresis_plays) + 1e-12


@pytest.mark.parametrize("kwargs, field", [
    (dict(dead_zone=-0.1), "dead_zone"), (dict(u_lim=0.1), "u_lim"), (dict(u_lim=0.05), "u_lim"),
    (dict(u_lim=math.inf), "u_lim"), (dict(backlash=-1.0), "backlash"), (dict(rate_limit=math.nan), "rate_limit"),
    (dict(hysteresis_plays=0), "hysteresis_plays"), (dict(dt=0.0), "dt")])
def test_invalid_parameters_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ActuatorParams(**kwargs)


def test_the_array_characteristic_is_the_scalar_one():
    import numpy as np

    from pendulum_sim.actuator import dead_zone_saturation, dead_zone_saturation_array

    u = np.linspace(-3.0, 3.0, 601)
    dz, lim = np.full_like(u, 0.1), np.full_like(u, 1.2)
    assert np.array_equal(dead_zone_saturation_array(u, dz, lim), [dead_zone_saturation(v, 0.1, 1.2) for v in u])
