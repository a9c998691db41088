"""The metric definitions on trajectories whose answers are known by hand."""
import math
from dataclasses import replace

import numpy as np
import pytest

from aofc_experiments import metrics, scenarios
from aofc_experiments.closed_loop import COLUMNS, Trajectory
from aofc_experiments.report import json_safe
from reference_gen.reference import ReferenceParams, reference

DEFAULT_REFERENCE = ReferenceParams()


def synthetic(y_of_t, duration=20.0, ref=DEFAULT_REFERENCE, u=None) -> Trajectory:
    scenario = replace(scenarios.get("proposed"), reference=ref, duration=duration)
    t = np.arange(int(round(duration * 1000))) / 1000.0
    data = {c: np.zeros_like(t) for c in COLUMNS}
    data["t"] = t
    data["y_d"] = np.array([reference(ref, s) for s in t])
    data["y"] = y_of_t(t, data["y_d"])
    data["y_m"] = data["y"] + 0.02
    data["u"] = np.zeros_like(t) if u is None else u(t)
    data["phi"] = 0.5 * np.ones_like(t)
    data["u_nn"] = 0.4 * np.ones_like(t)
    return Trajectory(scenario, data)


def test_a_ten_percent_shortfall_gives_it_as_every_error():
    traj = synthetic(lambda t, yd: 0.9 * yd)
    m = metrics.compute(traj, traj)
    assert m["rms_track"] == pytest.approx(0.1)
    assert m["ss_error"] == pytest.approx(0.1)
    assert m["rms_model"] == pytest.approx(0.02)
    assert m["rms_vs_nominal"] == 0.0
    assert m["rms_phi"] == pytest.approx(0.5) and m["rms_phi_err"] == pytest.approx(0.1)
    assert m["overshoot_pct"] == 0.0 and m["finite"] is True


def test_ss_error_uses_only_the_last_tenth_of_each_half_period_after_the_first_period():
    def y(t, yd):
        out = yd.copy()
        phase = (t % 2.5) / 2.5
        out[phase < 0.9] += 5.0     # a huge error outside the windows does not count
        out[t < 5.0] += 3.0          # nor does the first period
        return out
    assert metrics.ss_error(synthetic(y)) == pytest.approx(0.0, abs=1e-12)


def test_overshoot_is_the_mean_peak_beyond_the_new_level():
    def y(t, yd):
        out = yd.copy()
        after_edge = (t % 2.5) < 0.1
        return out + np.where(after_edge, 0.1 * np.sign(yd), 0.0)
    # first edge jumps 1 rad (rest → +1): 10%; later edges jump 2 rad: 5%
    assert metrics.overshoot_pct(synthetic(y)) == pytest.approx((10.0 + 7 * 5.0) / 8)


def test_saturation_and_dead_zone_fractions():
    u = lambda t: np.where(t < 5.0, 2.0, np.where(t < 10.0, 0.05, 0.5))  # noqa: E731
    m = metrics.compute(synthetic(lambda t, yd: yd, u=u), None)
    assert m["sat_fraction"] == pytest.approx(0.25)
    assert m["deadzone_fraction"] == pytest.approx(0.25)
    assert m["max_abs_u"] == 2.0
    assert math.isnan(m["rms_vs_nominal"])


def test_short_runs_and_sines_have_no_steady_state():
    assert math.isnan(metrics.ss_error(synthetic(lambda t, yd: yd, duration=4.0)))
    assert math.isnan(metrics.ss_error(synthetic(lambda t, yd: yd, ref=ReferenceParams(shape="sine"))))
    assert metrics.ss_error(synthetic(lambda t, yd: yd - 0.2, duration=5.0,
                                      ref=ReferenceParams(shape="step"))) == pytest.approx(0.2)


def test_a_nan_anywhere_is_reported():
    traj = synthetic(lambda t, yd: yd)
    traj.data["phi"][123] = math.nan
    assert metrics.compute(traj, None)["finite"] is False


def test_a_run_that_lost_samples_is_compared_with_the_nominal_at_its_own_times():
    """Realtime runs keep only the samples the loop answered, at wall-clock times."""
    nominal = synthetic(lambda t, yd: np.sin(t))
    run = synthetic(lambda t, yd: np.sin(t) + 0.1, duration=20.0)
    kept = np.ones(len(run), bool)
    kept[::7] = False  # every 7th sample lost
    lossy = Trajectory(run.scenario, {c: v[kept] for c, v in run.data.items()})
    assert metrics.compute(lossy, nominal)["rms_vs_nominal"] == pytest.approx(0.1)
    assert metrics.compute(run, nominal)["rms_vs_nominal"] == pytest.approx(0.1)


def test_every_metric_a_run_cannot_define_is_nan_and_says_why():
    def reason(value):
        assert math.isnan(value)
        return value.reason
    short = metrics.compute(synthetic(lambda t, yd: yd, duration=7.0), None)  # 1.4 periods: no steady window
    assert reason(short["ss_error"]) == "run shorter than one reference period plus a half-period"
    assert reason(short["rms_vs_nominal"]) == "no nominal run"
    assert math.isfinite(metrics.compute(synthetic(lambda t, yd: yd, duration=7.5), None)["ss_error"])
    sine = synthetic(lambda t, yd: yd, duration=8.0, ref=ReferenceParams(shape="sine"))
    assert reason(metrics.ss_error(sine)) == "a sine reference has no steady state"
    assert reason(metrics.overshoot_pct(sine)) == "no jump of the reference within the run"
    late_step = synthetic(lambda t, yd: yd, duration=1.0, ref=ReferenceParams(shape="step", start=2.0))
    assert reason(metrics.ss_error(late_step)) == "run ends before the step"
    diverged = synthetic(lambda t, yd: np.where(t < 6.0, yd, np.nan))
    values = metrics.compute(diverged, None)
    assert values["finite"] is False and reason(values["rms_track"]) == "a signal of the run is not finite"
    assert reason(metrics.rms(np.array([]))) == "no samples"


def test_an_undefined_metric_keeps_its_reason_through_a_process_pool_and_is_null_in_json():
    import json
    import pickle


    value = pickle.loads(pickle.dumps(metrics.Undefined("no nominal run")))
    assert math.isnan(value) and value.reason == "no nominal run"
    assert json.dumps(json_safe({"ss_error": value})) == '{"ss_error": null}'


def test_extrema_per_half_period_tell_settling_from_oscillating():
    """A response that settles on each level turns once per half-period (at the next edge). On
    the square wave itself a 2-Hz ripple of 0.05 rad gives 5 periods, 10 extrema, per
    half-period, plus at most a turn at each edge (where the window cuts a ripple period, one
    more or less); a ripple below EXTREMUM_SWING on the settling response adds none."""
    def settle(t, yd):
        return yd * (1.0 - np.exp(-((t % 2.5) / 0.2)))
    assert metrics.extrema_per_half_period(synthetic(settle)) == pytest.approx(1.0)
    ripple = metrics.extrema_per_half_period(synthetic(lambda t, yd: yd + 0.05 * np.sin(4 * np.pi * t)))
    assert 10.0 <= ripple <= 12.0
    small = 0.4 * metrics.EXTREMUM_SWING
    assert metrics.extrema_per_half_period(
        synthetic(lambda t, yd: settle(t, yd) + small * np.sin(4 * np.pi * t))) == pytest.approx(1.0)
    assert math.isnan(metrics.extrema_per_half_period(synthetic(settle, duration=8.7)))  # shorter than 8.75 s


def test_phi_tracking_splits_the_spectrum_at_5_rad_s_and_takes_u_dc_into_the_compensation():
    """Φ = a sine of 0.94 rad/s plus one of 20.1 rad/s (3 and 64 whole periods in 20 s, so each lies
    in one DFT bin): u_nn = the slow one tracks Φ below the split only; with u_dc = −(the fast one)
    the compensation u_nn − u_dc of (16) is Φ itself."""
    traj = synthetic(lambda t, yd: yd)
    t = traj["t"]
    slow, fast = np.sin(2 * np.pi * 3 / 20.0 * t), 0.5 * np.sin(2 * np.pi * 64 / 20.0 * t)
    traj.data.update(phi=slow + fast, u_nn=slow, u_dc=-fast)
    m = metrics.compute(traj, None)
    assert m["phi_ratio_low"] == pytest.approx(0.0, abs=1e-12)
    assert m["phi_ratio_high"] == pytest.approx(1.0, abs=1e-12)
    assert m["rms_phi_err"] / m["rms_phi"] == pytest.approx(0.5 / np.sqrt(1.0 + 0.25), rel=1e-3)
    for key in ("comp_ratio", "comp_ratio_low", "comp_ratio_high", "comp_ratio_off_edges"):
        assert m[key] == pytest.approx(0.0, abs=1e-12), key


def test_the_off_edges_ratios_leave_out_the_20_ms_after_each_edge():
    """A spike of Φ in the EDGE_WINDOW_S after each of the 8 edges of a 20-s square wave, which
    u_nn misses, counts in the whole-run ratio only; a constant Φ has no part above the split."""
    traj = synthetic(lambda t, yd: yd)
    t = traj["t"]
    spike = ((t % 2.5) < metrics.EDGE_WINDOW_S - 1e-9).astype(float)
    traj.data.update(phi=1.0 + 3.0 * spike, u_nn=np.ones_like(t))
    m = metrics.compute(traj, None)
    assert m["phi_ratio_off_edges"] == 0.0
    assert m["rms_phi_err"] == pytest.approx(3.0 * np.sqrt(spike.mean()))
    constant = synthetic(lambda t, yd: yd)
    m = metrics.compute(constant, None)
    assert m["phi_ratio_low"] == pytest.approx(0.2) and m["phi_ratio_off_edges"] == pytest.approx(0.2)
    assert math.isnan(m["phi_ratio_high"]) and m["phi_ratio_high"].reason == "Φ has no part there"
