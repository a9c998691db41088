"""`rig study`: the readings of the open choices, the claims' rules, the tasks and the files."""
import json
import math
from dataclasses import asdict, fields

import pytest

from aofc_controller.params import ControllerParams
from aofc_rig import experiment, readings, scenarios, study
from conftest import run_process

SHORT_DURATIONS = (9.0, 9.0)
"""[s]: about the shortest runs whose ss_error and extrema are defined (8.75 s)."""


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
    for name in study.RUNS:
        base, mine = scenarios.get(name).controller, r.scenario(name).controller
        changed = {f.name for f in fields(ControllerParams) if getattr(base, f.name) != getattr(mine, f.name)}
        assert changed == set(readings.OPEN), name
        assert asdict(r) == {k: getattr(mine, k) for k in readings.OPEN}
    assert readings.Reading().controller(ControllerParams()) == ControllerParams()  # the default is today's
    assert r.scenario("no_dc").controller.use_dc is False and r.scenario("no_dc", 7.0).duration == 7.0


def _holding() -> dict[str, dict[str, float]]:
    """Metrics under which every claim holds, each 10% inside its threshold."""
    m = {name: {"ss_error": 0.02, "rms_vs_nominal": 0.05, "rms_phi": 1.0, "rms_phi_err": 0.5, "rms_model": 0.05,
                "extrema_per_half_period": 1.0, "max_abs_y": 1.0, "max_abs_u": 1.0, "finite": True}
         for name in study.RUNS}
    m["baseline"]["ss_error"] = 0.02 * study.SS_IMPROVEMENT * 1.1
    m["proposed"]["rms_vs_nominal"] = study.NEAR_NOMINAL_RAD / 1.1
    m["proposed"]["rms_phi_err"] = study.NN_TRACKS_PHI / 1.1
    m["no_nn"]["rms_model"] = 0.05 * study.NO_NN_MODEL_GAP * 1.1
    m["no_dc"].update(extrema_per_half_period=study.OSCILLATION_RATIO * 1.1, max_abs_y=study.BOUND_Y_RAD / 1.1,
                      max_abs_u=study.BOUND_U_V / 1.1)
    m["large_ch"]["rms_model"] = study.CH_TRACKS_MODEL_RAD / 1.1
    m["large_no_ch"]["rms_model"] = study.CH_TRACKS_MODEL_RAD / 1.1 * study.HEDGE_NEEDED * 1.1
    return m


@pytest.mark.parametrize("run, key, value, broken", [
    ("baseline", "ss_error", 0.02 * study.SS_IMPROVEMENT * 0.9, {"ss_improvement"}),
    ("proposed", "rms_vs_nominal", study.NEAR_NOMINAL_RAD * 1.1, {"near_nominal"}),
    ("proposed", "rms_phi_err", study.NN_TRACKS_PHI * 1.1, {"nn_tracks_phi"}),
    ("no_nn", "rms_model", 0.05 * study.NO_NN_MODEL_GAP * 0.9, {"no_nn_model_gap"}),
    ("no_dc", "max_abs_y", study.BOUND_Y_RAD * 1.1, {"no_dc_bounded_oscillatory"}),
    ("no_dc", "max_abs_u", study.BOUND_U_V * 1.1, {"no_dc_bounded_oscillatory"}),
    ("no_dc", "finite", False, {"no_dc_bounded_oscillatory"}),
    ("no_dc", "extrema_per_half_period", study.OSCILLATION_RATIO * 0.9, {"no_dc_bounded_oscillatory"}),
    ("large_no_ch", "rms_model", study.CH_TRACKS_MODEL_RAD * study.HEDGE_NEEDED * 0.9 / 1.1, {"hedge_needed"}),
    ("large_ch", "rms_model", study.CH_TRACKS_MODEL_RAD * 1.1, {"ch_tracks_model", "hedge_needed"}),
    ("proposed", "ss_error", math.nan, {"ss_improvement"}),  # undefined: the claim does not hold
])
def test_each_claim_falls_with_its_own_threshold(run, key, value, broken):
    m = _holding()
    assert all(study.judge(m).values())
    m[run][key] = value
    assert {name for name, held in study.judge(m).items() if not held} == broken


@pytest.fixture(scope="module")
def small_study():
    return experiment.json_safe(study.run(3, seed=4, workers=2, durations=SHORT_DURATIONS, per_task=2))


def test_a_study_does_not_depend_on_the_processes_it_runs_on(small_study):
    assert experiment.json_safe(study.run(3, seed=4, workers=1, durations=SHORT_DURATIONS, per_task=2)) == small_study


def test_a_study_judges_the_metrics_it_reports(small_study):
    assert small_study["claims"] == list(study.NAMES) and len(small_study["readings"]) == 3
    assert small_study["default"]["params"] == asdict(readings.Reading())
    assert [r["params"] for r in small_study["readings"]] == [asdict(r) for r in readings.draw(3, 4)]
    for r in [small_study["default"], *small_study["readings"]]:
        assert set(r["metrics"]) == set(study.RUNS)
        nan = {k: {key: math.nan if v is None else v for key, v in m.items()} for k, m in r["metrics"].items()}
        assert r["claims"] == study.judge(nan)
        assert r["metrics"]["baseline"]["rms_vs_nominal"] is not None  # the nominal of its discretization
    ranks = study.ranked(small_study)
    counts = [sum(r["claims"].values()) for _, r in ranks]
    assert counts == sorted(counts, reverse=True)


def test_study_md_ranks_and_counts_the_readings(small_study):
    text = study.markdown(small_study, top=3)
    for c in study.CLAIMS:
        assert f"| `{c.name}` | {c.figure} | {study.cell(c.rule)} |" in text
    assert "| default |" in text and "| 3 |" in text.split("## The 3 best")[1]


@pytest.mark.process
def test_rig_study_writes_its_files(rig_exe, tmp_path):
    """The real durations (40 s and 20 s) on two readings: one task."""
    out = run_process([rig_exe, "study", "--budget", "1", "--seed", "5", "--out", str(tmp_path)], timeout=600)
    assert out.returncode == 0 and "Traceback" not in out.stderr, out.stderr
    document = json.loads((tmp_path / "study.json").read_text())
    assert document["claims"] == list(study.NAMES) and document["durations_s"] == [study.LONG, study.SHORT]
    assert len(document["readings"]) == 1 and document["seed"] == 5
    default = document["default"]["metrics"]
    assert default["proposed"]["ss_error"] == pytest.approx(0.0262, abs=5e-4)  # README: Q = I at 40 s
    assert (tmp_path / "study.md").read_text() in out.stdout
    assert (tmp_path / "study.png").stat().st_size > 50_000 and (tmp_path / "findings.png").stat().st_size > 50_000
    assert json.loads((tmp_path / "findings.json").read_text())["condition"][0]["holds_18"] is False
    assert "2 readings (the default and 1 drawn)" in out.stdout


def test_an_unknown_preset_names_the_choices():
    with pytest.raises(ValueError, match="choose one of: default, rate_weighted"):
        readings.preset("nope")


def test_the_rate_weighted_preset_reproduces_six_claims_and_the_default_five():
    """README, "Which readings ...": the preset saves Fig. 13b and keeps every other claim but
    Fig. 12b; the default misses both (40-s and 20-s runs, as in the study)."""
    default, preset = study.evaluate(([readings.preset("default"), readings.preset("rate_weighted")],
                                      study.LONG, study.SHORT))
    assert [n for n, held in default["claims"].items() if not held] == ["nn_tracks_phi", "no_dc_bounded_oscillatory"]
    assert [n for n, held in preset["claims"].items() if not held] == ["nn_tracks_phi"]
    mine, theirs = preset["metrics"], default["metrics"]
    for run, key in (("proposed", "ss_error"), ("proposed", "rms_vs_nominal"), ("proposed", "rms_phi_err")):
        assert mine[run][key] < theirs[run][key], (run, key)
    assert mine["proposed"]["ss_error"] == pytest.approx(0.0106, abs=5e-4)
    assert mine["no_dc"]["max_abs_u"] < 2.0 and mine["no_dc"]["extrema_per_half_period"] >= 2.0


@pytest.mark.process
def test_a_reading_reaches_the_controller_node(rig_exe):
    """`--reading` on `rig sim`: the graph in lockstep gives the headless loop's numbers under
    the preset, and they are not the default's."""
    def metrics_of(*flags):
        out = run_process([rig_exe, "sim", "--duration", "2", "--json", *flags], 300)
        assert out.returncode == 0, out.stderr
        report = json.loads(out.stdout)
        return {k: report[k] for k in ("rms_track", "rms_model", "rms_phi_err", "max_abs_u")}
    preset = metrics_of("--headless", "--reading", "rate_weighted")
    assert metrics_of("--reading", "rate_weighted") == preset
    assert metrics_of("--headless") != preset


def test_the_readme_states_each_claim_as_the_code_judges_it():
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    for c in study.CLAIMS:
        assert f"| `{c.name}` | {c.figure} | {study.cell(c.rule)} |" in readme, c.name
