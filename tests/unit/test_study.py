"""`rig study`: the readings of the open choices and the claims' rules (the study's runs, on local
processes and at full length, and `rig study` itself: tests/system/test_study_runs.py; on a Dask
cluster: tests/system/test_cluster.py)."""
import math
from dataclasses import asdict, fields, replace

import pytest

from aofc_controller.params import ControllerParams
from aofc_experiments import claims, readings, scenarios, study


def test_readings_are_a_pure_function_of_the_seed_and_stay_in_the_space():
    first, again, other = readings.draw(200, 1), readings.draw(200, 1), readings.draw(200, 2)
    assert first == again and first != other
    space = readings.Space()
    for r in first:
        assert all(space.q[0] <= q <= space.q[1] for q in (r.lyapunov_q1, r.lyapunov_q2, r.lyapunov_q3))
        assert space.delay_samples[0] <= r.delay_samples <= space.delay_samples[1]
        assert space.sigmoid_slope[0] <= r.sigmoid_slope <= space.sigmoid_slope[1]
        assert space.init_weight_scale[0] <= r.init_weight_scale <= space.init_weight_scale[1]
    assert {r.discretization for r in first} == set(space.discretizations)
    delays = [r.delay_samples for r in first]
    assert min(delays) == 1 and max(delays) >= 40  # the ends of 1-50 are reached


def test_a_reading_changes_the_open_choices_and_nothing_else():
    r = readings.Reading(0.1, 2.0, 30.0, 3, 2.5, 1.5, "tustin")
    for name in claims.RUNS:
        base, mine = scenarios.get(name).controller, r.scenario(name).controller
        changed = {f.name for f in fields(ControllerParams) if getattr(base, f.name) != getattr(mine, f.name)}
        assert changed == set(readings.OPEN), name
        assert {k: asdict(r)[k] for k in readings.OPEN} == {k: getattr(mine, k) for k in readings.OPEN}
    assert readings.Reading().controller(ControllerParams()) == ControllerParams()  # the default is today's
    assert r.scenario("no_dc").controller.use_dc is False and r.scenario("no_dc", 7.0).duration == 7.0
    assert readings.departure(r) == 0.0


def test_a_departure_changes_the_printed_values_it_names_and_says_how_far():
    """Γ_M ×10 is one decade, k ÷10 another, the observer twice as fast log10(2), e-modification and
    the observer with its input term one each."""
    r = readings.Reading(gamma_m=5.0, sigma_mod=0.13, observer_speed=2.0, modification="e", teaching="input")
    printed = ControllerParams()
    mine = r.controller(printed)
    changed = {f.name for f in fields(ControllerParams) if getattr(printed, f.name) != getattr(mine, f.name)}
    assert changed == {"gamma_m", "sigma_mod", "observer_pole_re", "observer_pole_im", "modification", "teaching"}
    assert mine.observer_poles[0] == 2.0 * printed.observer_poles[0]
    assert readings.departure(r) == pytest.approx(1.0 + 1.0 + math.log10(2.0) + 1.0 + 1.0)
    assert readings.departure(readings.Reading(n_hidden=40)) == pytest.approx(math.log10(2.0))


def test_each_space_draws_what_it_names_and_leaves_the_rest_as_printed():
    open_only, departures, both = (readings.draw(150, 3, which=w) for w in readings.SPACES)
    printed, space = readings.Reading(), readings.DepartureSpace()
    assert all(getattr(r, k) == getattr(printed, k) for r in open_only for k in readings.DEPARTURES)
    assert all(getattr(r, k) == getattr(printed, k) for r in departures for k in readings.OPEN)
    assert [{k: getattr(r, k) for k in readings.OPEN} for r in both] == \
        [{k: getattr(r, k) for k in readings.OPEN} for r in open_only]  # the open draws come first
    for r in departures:
        assert all(space.gamma[0] <= g <= space.gamma[1] for g in (r.gamma_m, r.gamma_n))
        assert space.sigma_mod[0] <= r.sigma_mod <= space.sigma_mod[1]
        assert space.observer_speed[0] <= r.observer_speed <= space.observer_speed[1]
        assert readings.departure(r) > 0.0
    for name, values in (("n_hidden", space.hidden), ("teaching", space.teachings),
                         ("modification", space.modifications)):
        assert {getattr(r, name) for r in departures} == set(values), name
    changed = [sum(getattr(r, k) != getattr(printed, k) for k in readings.DEPARTURES) for r in departures]
    assert set(changed) == set(range(space.changed[0], space.changed[1] + 1))  # some departures per reading
    assert departures == readings.draw(150, 3, which="departures")
    with pytest.raises(ValueError, match="choose one of: open, departures, all"):
        readings.draw(1, 0, which="some")


def test_shrinking_a_reading_departs_less_and_keeps_the_open_choices():
    r = readings.Reading(lyapunov_q2=4.0, gamma_m=8.0, sigma_mod=0.13, n_hidden=80, teaching="input")
    smaller = readings.shrink(r)
    assert len(smaller) == 4 + 1  # each of the four departures put back alone, and all numeric ones halfway
    assert all(readings.departure(s) < readings.departure(r) for s in smaller)
    assert all(s.lyapunov_q2 == 4.0 for s in smaller)
    halfway = smaller[-1]
    assert (halfway.gamma_m, halfway.n_hidden, halfway.teaching) == (2.0, 40, "input")
    assert halfway.sigma_mod == pytest.approx(math.sqrt(0.13 * 1.3))
    assert readings.shrink(readings.Reading(lyapunov_q1=3.0)) == []


def test_compass_steps_move_one_real_valued_departure_each_by_the_step():
    r = readings.Reading(lyapunov_q2=4.0, gamma_m=8.0, n_hidden=80, teaching="input")
    stepped = readings.steps(r, 0.25)
    assert len(stepped) == 2 * len(readings.STEPPED)
    for s, (name, sign) in zip(stepped, [(n, sign) for n in readings.STEPPED for sign in (1, -1)], strict=True):
        assert getattr(s, name) == pytest.approx(getattr(r, name) * 10 ** (0.25 * sign), rel=1e-12)
        assert replace(s, **{name: getattr(r, name)}) == r  # nothing else moved
    back = readings.steps(readings.Reading(gamma_m=0.5 * 10 ** 0.25), 0.25)[1]
    assert back == readings.Reading()  # a step onto the printed value gives the printed value itself


def _document(rows: list[tuple[dict[str, bool], float]], default: dict[str, bool], space: str = "departures") -> dict:
    """A study's document from (claims, departure) per reading: the ranking and where each claim holds
    need nothing else."""
    metrics = {name: {"ss_error": 0.02, "rms_vs_nominal": 0.05, "extrema_per_half_period": 1.0, "rms_phi": 1.0,
                      "rms_phi_err": 0.8} for name in claims.RUNS}

    def row(held: dict[str, bool], distance: float) -> dict:
        return {"params": asdict(readings.Reading()), "claims": held, "metrics": metrics, "departure": distance}
    return {"seed": 0, "space": space, "default": row(default, 0.0), "readings": [row(*r) for r in rows]}


def test_the_ranking_prefers_the_smallest_departure_that_holds_the_most_claims():
    every = dict.fromkeys(claims.NAMES, True)
    six = {**every, "nn_tracks_phi": False}
    printed = {**six, "no_dc_bounded_oscillatory": False}
    document = _document([(every, 2.5), (six, 0.0), (every, 1.2), (printed, 0.0)], printed)
    assert [i for i, _ in study.ranked(document)] == [2, 0, 1, 3]
    where = study.standing(document)
    assert where["ss_improvement"] == "holds under the printed values"
    assert where["no_dc_bounded_oscillatory"] == "holds under open choices only (the printed values kept)"
    assert where["nn_tracks_phi"] == "needs a departure: the smallest, 1.2 decades, is reading 3"
    text = study.markdown(document, top=4)
    assert "# Study of departures from the printed values: 4 readings" in text
    assert "| 1 (reading 3) | 7 | 1.2 |" in text and "needs a departure: the smallest, 1.2 decades" in text
    nowhere = study.standing(_document([(printed, 1.0)], printed))
    assert nowhere["nn_tracks_phi"] == "holds in no reading of this study"


def _holding() -> dict[str, dict[str, float]]:
    """Metrics under which every claim holds, each 10% inside its threshold."""
    m = {name: {"ss_error": 0.02, "rms_vs_nominal": 0.05, "rms_phi": 1.0, "rms_phi_err": 0.5, "rms_model": 0.05,
                "extrema_per_half_period": 1.0, "max_abs_y": 1.0, "max_abs_u": 1.0, "finite": True}
         for name in claims.RUNS}
    m["baseline"]["ss_error"] = 0.02 * claims.SS_IMPROVEMENT * 1.1
    m["proposed"]["rms_vs_nominal"] = claims.NEAR_NOMINAL_RAD / 1.1
    m["proposed"]["rms_phi_err"] = claims.NN_TRACKS_PHI / 1.1
    m["no_nn"]["rms_model"] = 0.05 * claims.NO_NN_MODEL_GAP * 1.1
    m["no_dc"].update(extrema_per_half_period=claims.OSCILLATION_RATIO * 1.1, max_abs_y=claims.BOUND_Y_RAD / 1.1,
                      max_abs_u=claims.BOUND_U_V / 1.1)
    m["large_ch"]["rms_model"] = claims.CH_TRACKS_MODEL_RAD / 1.1
    m["large_no_ch"]["rms_model"] = claims.CH_TRACKS_MODEL_RAD / 1.1 * claims.HEDGE_NEEDED * 1.1
    return m


@pytest.mark.parametrize("run, key, value, broken", [
    ("baseline", "ss_error", 0.02 * claims.SS_IMPROVEMENT * 0.9, {"ss_improvement"}),
    ("proposed", "rms_vs_nominal", claims.NEAR_NOMINAL_RAD * 1.1, {"near_nominal"}),
    ("proposed", "rms_phi_err", claims.NN_TRACKS_PHI * 1.1, {"nn_tracks_phi"}),
    ("no_nn", "rms_model", 0.05 * claims.NO_NN_MODEL_GAP * 0.9, {"no_nn_model_gap"}),
    ("no_dc", "max_abs_y", claims.BOUND_Y_RAD * 1.1, {"no_dc_bounded_oscillatory"}),
    ("no_dc", "max_abs_u", claims.BOUND_U_V * 1.1, {"no_dc_bounded_oscillatory"}),
    ("no_dc", "finite", False, {"no_dc_bounded_oscillatory"}),
    ("no_dc", "extrema_per_half_period", claims.OSCILLATION_RATIO * 0.9, {"no_dc_bounded_oscillatory"}),
    ("large_no_ch", "rms_model", claims.CH_TRACKS_MODEL_RAD * claims.HEDGE_NEEDED * 0.9 / 1.1, {"hedge_needed"}),
    ("large_ch", "rms_model", claims.CH_TRACKS_MODEL_RAD * 1.1, {"ch_tracks_model", "hedge_needed"}),
    ("proposed", "ss_error", math.nan, {"ss_improvement"}),  # undefined: the claim does not hold
])
def test_each_claim_falls_with_its_own_threshold(run, key, value, broken):
    m = _holding()
    assert all(claims.judge(m).values())
    m[run][key] = value
    assert {name for name, held in claims.judge(m).items() if not held} == broken


def test_an_unknown_preset_names_the_choices():
    with pytest.raises(ValueError, match="choose one of: default, rate_weighted, fig12"):
        readings.preset("nope")


def test_the_docs_state_each_claim_as_the_code_judges_it():
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[2] / "docs" / "study.md").read_text()
    for c in claims.CLAIMS:
        assert f"| `{c.name}` | {c.figure} | {study.cell(c.rule)} |" in readme, c.name


def test_the_scan_lays_out_the_smallest_departures_one_and_two_at_a_time():
    scan, printed = readings.near(), readings.Reading()
    changed = [[k for k in readings.DEPARTURES if getattr(r, k) != getattr(printed, k)] for r in scan]
    alone, pairs = [c for c in changed if len(c) == 1], [c for c in changed if len(c) == 2]
    assert len(alone) + len(pairs) == len(scan) == len(set(scan))
    space = readings.DepartureSpace()
    named = sum(len(options) - 1 for options in (space.modifications, space.hidden, space.teachings))
    assert len(alone) == 2 * len(readings.ALONE_DECADES) * len(readings.STEPPED) + named
    assert len(pairs) == math.comb(len(readings.STEPPED), 2) * (2 * len(readings.PAIR_DECADES)) ** 2
    assert all(getattr(r, k) == getattr(printed, k) for r in scan for k in readings.OPEN)
    assert readings.Reading(gamma_m=0.5 * 10 ** 0.5, sigma_mod=1.3 * 10 ** 0.5) in scan
    assert min(map(readings.departure, scan)) == pytest.approx(0.25)
