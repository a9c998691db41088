"""`rig study`'s runs: a small study on local processes (the fixture ``small_study``: conftest.py),
the presets' claims in the study's 40-s and 20-s runs, and `rig study` and `rig sim --reading` as
a user runs them. Here, not in tests/unit, for their time: each is tens of seconds of runs (the
readings and the claims' rules: tests/unit/test_study.py)."""
import json
import math
from dataclasses import asdict

import pytest

from aofc_experiments import claims, readings, study
from aofc_experiments.report import json_safe
from support import STUDY_SHORT_DURATIONS as SHORT_DURATIONS, run_process


def test_a_study_does_not_depend_on_the_processes_it_runs_on(small_study):
    assert json_safe(study.run(3, seed=4, workers=1, durations=SHORT_DURATIONS, per_task=2)) == small_study


def test_a_study_judges_the_metrics_it_reports(small_study):
    assert small_study["claims"] == list(claims.NAMES) and len(small_study["readings"]) == 3
    assert small_study["default"]["params"] == asdict(readings.Reading())
    assert [r["params"] for r in small_study["readings"]] == [asdict(r) for r in readings.draw(3, 4)]
    for r in [small_study["default"], *small_study["readings"]]:
        assert set(r["metrics"]) == set(claims.RUNS)
        nan = {k: {key: math.nan if v is None else v for key, v in m.items()} for k, m in r["metrics"].items()}
        assert r["claims"] == claims.judge(nan)
        assert r["metrics"]["baseline"]["rms_vs_nominal"] is not None  # the nominal of its discretization
    ranks = study.ranked(small_study)
    counts = [sum(r["claims"].values()) for _, r in ranks]
    assert counts == sorted(counts, reverse=True)


def test_study_md_ranks_and_counts_the_readings(small_study):
    text = study.markdown(small_study, top=3)
    for c in claims.CLAIMS:
        assert f"| `{c.name}` | {c.figure} | {study.cell(c.rule)} |" in text
    ranks = text.split("## The 3 best")[1]
    assert "| default |" in text and all(f"(reading {n}) |" in ranks for n in (1, 2, 3))
    assert [line.split(" (")[0] for line in ranks.splitlines() if line.startswith("| ") and "(reading" in line] \
        == ["| 1", "| 2", "| 3"]


def test_a_departures_study_refines_its_best_reading_toward_the_printed_values_and_by_compass_steps():
    """`--space departures`: the drawn readings, then (one round, one reading, here) the best of them
    refined: shrunk toward the printed values, each departing less, and its compass steps of
    STEP_DECADES; study.md names where each came from."""
    document = study.run(2, seed=3, workers=1, durations=(3.0, 3.0), per_task=8, space="departures",
                         refine=(1, 1), scan=False)  # too short for most claims: the ranking goes by departure
    rows = document["readings"]
    drawn = [r for r in rows if "parent" not in r]
    assert [r["params"] for r in drawn] == [asdict(r) for r in readings.draw(2, 3, which="departures")]
    refined = [r for r in rows if "parent" in r]
    best = min(range(len(drawn)), key=lambda i: study._order(drawn[i]))
    assert refined and {r["parent"] for r in refined} == {best}
    around = readings.Reading(**drawn[best]["params"])
    shrunk, stepped = readings.shrink(around), readings.steps(around, study.STEP_DECADES)
    assert [r["params"] for r in refined] == [asdict(r) for r in shrunk + stepped]
    assert all(r["departure"] < drawn[best]["departure"] for r in refined[:len(shrunk)])
    text = study.markdown(json_safe(document), top=10)
    assert f"and {len(refined)} refined from the best of them" in text and f"refined from {best + 1})" in text


@pytest.fixture(scope="module")
def presets() -> dict[str, dict]:
    """Every preset as the study judges it (40-s and 20-s runs), in one batch."""
    names = list(readings.PRESETS)
    return dict(zip(names, study.evaluate(([readings.preset(n) for n in names], claims.LONG, claims.SHORT)),
                    strict=True))


def test_a_claims_margin_is_above_one_where_it_holds(presets):
    """claims.Claim.margin, which the refinement ranks by, agrees with the claim's rule on real runs."""
    for name, row in presets.items():
        for c in claims.CLAIMS:
            assert (c.margin(row["metrics"]) >= 1.0) == row["claims"][c.name], (name, c.name)
        missed = [n for n, ok in row["claims"].items() if not ok]
        assert (claims.nearness(row["metrics"], missed) < 1.0) == bool(missed)


def test_the_rate_weighted_preset_reproduces_six_claims_and_the_default_five(presets):
    """docs/study.md, "What it found": the preset saves Fig. 13b and keeps every other claim but
    Fig. 12b; the default misses both (40-s and 20-s runs, as in the study)."""
    default, preset = presets["default"], presets["rate_weighted"]
    assert [n for n, held in default["claims"].items() if not held] == ["nn_tracks_phi", "no_dc_bounded_oscillatory"]
    assert [n for n, held in preset["claims"].items() if not held] == ["nn_tracks_phi"]
    mine, theirs = preset["metrics"], default["metrics"]
    for run, key in (("proposed", "ss_error"), ("proposed", "rms_vs_nominal"), ("proposed", "rms_phi_err")):
        assert mine[run][key] < theirs[run][key], (run, key)
    assert mine["proposed"]["ss_error"] == pytest.approx(0.0106, abs=5e-4)
    assert mine["no_dc"]["max_abs_u"] < 2.0 and mine["no_dc"]["extrema_per_half_period"] >= 2.0


def test_rig_study_writes_its_files(rig_exe, tmp_path):
    """The real durations (40 s and 20 s) on two readings: one task."""
    out = run_process([rig_exe, "study", "--budget", "1", "--seed", "5", "--out", str(tmp_path)], timeout=600)
    assert out.returncode == 0 and "Traceback" not in out.stderr, out.stderr
    document = json.loads((tmp_path / "study.json").read_text())
    assert document["claims"] == list(claims.NAMES) and document["durations_s"] == [claims.LONG, claims.SHORT]
    assert len(document["readings"]) == 1 and document["seed"] == 5
    default = document["default"]["metrics"]
    assert default["proposed"]["ss_error"] == pytest.approx(0.0262, abs=5e-4)  # docs/study.md: Q = I at 40 s
    # the terminal gets the claims' summary and the paths; the readings' table is in study.md only
    assert [line.split()[0] for line in out.stdout.splitlines()[:len(claims.NAMES)]] == list(claims.NAMES)
    assert str((tmp_path / "study.md").resolve()) in out.stdout and "| reading" not in out.stdout
    assert len(out.stdout.splitlines()) == len(claims.NAMES) + 1
    assert (tmp_path / "study.png").stat().st_size > 50_000 and (tmp_path / "findings.png").stat().st_size > 50_000
    found = json.loads((tmp_path / "findings.json").read_text())
    assert found["condition"][0]["holds_18"] is False
    assert found["claims"]["default"]["claims"] == document["default"]["claims"]  # finding 5, judged as the study does
    assert set(found["claims"]) == set(readings.PRESETS)
    assert "5. Where each of Section V's seven claims" in (tmp_path / "study.md").read_text()
    assert "2 readings (the default and 1 drawn)" in out.stdout


def test_the_fig12_preset_holds_all_seven_claims(presets):
    """docs/study.md, "Departures from the printed values: `--space departures`": the departures
    study's best reading, Γ_M = 2.27 and k = 3.08, reproduces Fig. 12b (rms_phi_err/rms_phi 0.699,
    the claim's threshold 0.7) and keeps the other six, at a departure of 33/32 decades."""
    fig12 = presets["fig12"]
    assert all(fig12["claims"].values()), fig12["claims"]
    proposed = fig12["metrics"]["proposed"]
    assert proposed["rms_phi_err"] / proposed["rms_phi"] == pytest.approx(0.6986, abs=5e-4)
    assert readings.departure(readings.preset("fig12")) == pytest.approx(33 / 32, abs=1e-9)


@pytest.mark.parametrize("preset", ["rate_weighted", "fig12"])
def test_a_reading_reaches_the_controller_node(rig_exe, preset):
    """`--reading` on `rig sim`: the graph in lockstep gives the headless loop's numbers under
    the preset (an open choice, or departures from the printed values), and they are not the default's."""
    def metrics_of(*flags):
        out = run_process([rig_exe, "sim", "--duration", "2", "--json", *flags], 300)
        assert out.returncode == 0, out.stderr
        report = json.loads(out.stdout)
        return {k: report[k] for k in ("rms_track", "rms_model", "rms_phi_err", "max_abs_u")}
    chosen = metrics_of("--headless", "--reading", preset)
    assert metrics_of("--reading", preset) == chosen
    assert metrics_of("--headless") != chosen
