"""`rig compare`: one table row per scenario and controller, a figure per scenario, and the paper's
controller's numbers as `rig sim` gives them."""
import json

import pytest

from aofc_experiments import scenarios
from aofc_rig import compare, sim


def test_compare_writes_its_table_and_figures_with_each_controller_s_own_numbers(tmp_path):
    result = compare.run(tmp_path, ["aofc", "pid"], ["proposed"], duration=1.0)
    assert [p.name for p in result.figures] == ["compare_proposed.png"] and result.figures[0].stat().st_size > 10_000
    table = (tmp_path / "compare.md").read_text().splitlines()
    assert [row.split(" | ")[:2] for row in table[2:]] == [["| proposed", "aofc"], ["| proposed", "pid"]]
    reports = json.loads((tmp_path / "compare.json").read_text())
    _, own = sim.evaluate(scenarios.get("proposed"), 1.0)
    assert reports["proposed"]["aofc"]["rms_track"] == own["rms_track"]
    assert reports["proposed"]["pid"]["controller"] == "pid" and reports["proposed"]["pid"]["rms_model"] is None


def test_compare_refuses_before_running_anything(tmp_path):
    with pytest.raises(ValueError, match="no controller named 'pdi'"):
        compare.run(tmp_path / "out", ["aofc", "pdi"], ["proposed"], duration=1.0)
    with pytest.raises(ValueError, match="nominal scenario has no rig"):
        compare.run(tmp_path / "out", ["aofc"], ["nominal"], duration=1.0)
    assert not (tmp_path / "out").exists()


def test_the_bench_s_headless_part_runs_and_times_the_hosted_controller():
    from aofc_rig.bench import lockstep as bench

    figures = bench.headless("proposed", 1.0, repeats=1, controller="pid")
    _, own = sim.evaluate(scenarios.with_controller(scenarios.get("proposed"), "pid"), 1.0)
    assert figures["headless_rms_vs_nominal"] == own["rms_vs_nominal"]
    assert figures["controller_step"]["p50_us"] > 0.0
    with pytest.raises(ValueError, match="no controller named"):
        bench.headless("proposed", 1.0, repeats=1, controller="pdi")
