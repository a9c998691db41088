"""One convention for a number a run cannot define: null (reason) in text, n/a in markdown,
null in JSON, never nan (aofc_experiments.report)."""
import json
import math

from aofc_experiments import sweep
from aofc_experiments.metrics import Undefined
from aofc_experiments.report import json_safe, markdown_cell, text, text_cell


def test_text_says_null_with_the_reason():
    assert text_cell(Undefined("no samples")) == "null (no samples)"
    assert text_cell(math.nan) == "null" and text_cell(None) == "null" and text_cell(math.inf) == "null"
    assert text_cell(0.123456789) == "0.123457" and text_cell(0.5, ".4f") == "0.5000"
    assert text({"ss_error": Undefined("diverged"), "finite": False}).splitlines() == [
        "ss_error  null (diverged)", "finite    False"]


def test_markdown_says_n_a():
    assert markdown_cell(Undefined("no samples")) == "n/a"
    assert markdown_cell(math.nan) == "n/a" and markdown_cell(None) == "n/a" and markdown_cell(-math.inf) == "n/a"
    assert markdown_cell(0.0123456) == "0.0123" and markdown_cell(3) == "3"


def test_json_says_null():
    safe = json_safe({"a": [math.nan, 1.0], "b": {"c": Undefined("x")}})
    assert json.dumps(safe) == '{"a": [null, 1.0], "b": {"c": null}}'


def test_a_sweep_table_of_runs_none_bounded_has_no_nan():
    rows = [{"scheme": scheme, "finite": False, "bounded": False, "ss_error": math.nan, "rms_model": math.nan}
            for scheme in sweep.SCHEMES]
    table = sweep.table(sweep.summary(rows))
    assert "nan" not in table.lower().replace("n/a", "")
    assert table.count("n/a / n/a / n/a") == 2 * len(sweep.SCHEMES)


def test_a_finite_run_that_diverged_says_it_diverged():
    """`rig paper`'s line and table: not "finite yes" beside a run at 6.1e9 rad."""
    from aofc_experiments import closed_loop, metrics, scenarios
    from aofc_rig import paper

    proposed = closed_loop.run(scenarios.get("proposed"), 1.0)
    report = metrics.compute(proposed, None)
    assert report["bounded"] is True and paper.outcome(report) == "bounded"
    proposed["y"][-1] = 6.1e9  # finite, far beyond BOUND × the 1-rad amplitude
    report = {**metrics.compute(proposed, None), "scenario": "no_dc", "mode": "headless", "wall_s": 1.0}
    assert report["finite"] is True and report["bounded"] is False and paper.outcome(report) == "diverged"
    assert " diverged " in paper._summary(report) and "finite" not in paper._summary(report)
    assert paper.table({"no_dc": {**report, "firm": True}}).splitlines()[-1].endswith("| diverged |")
