"""The paper's claims of Section V on the headless loop (the tests: section_v.py; through the
graph: tests/graph/test_claims_graph.py), and the claims beyond the paper, headless."""

import numpy as np
import pytest

from aofc_experiments import closed_loop, scenarios
from aofc_experiments.report import json_safe
from aofc_rig import sim
from section_v import (  # noqa: F401 (the claims of Section V, collected here on this module's reports)
    printed,
    test_baseline_has_a_large_steady_state_error,
    test_every_scenario_reports_every_metric_and_stays_finite,
    test_hedging_keeps_the_model_with_the_plant_at_3_rad,
    test_proposed_cuts_the_steady_state_error_at_least_threefold,
    test_the_nn_tracks_the_modelling_error,
    test_without_the_nn_model_and_plant_stay_apart,
)


@pytest.fixture(scope="module")
def headless_reports():
    return printed({name: sim.evaluate(s)[1] for name, s in scenarios.SCENARIOS.items()})


@pytest.fixture
def reports(headless_reports):
    """The reports the claims of section_v.py are tests of: the headless loop's."""
    return headless_reports


@pytest.mark.parametrize("name", ["backlash", "hysteresis", "rate_limit", "sensor_noise"])
def test_the_scheme_also_handles_the_nonlinearities_the_paper_only_names(headless_reports, name):
    """Section I claims "dead zone, backlash, hysteresis and saturation"; Fig. 2 names sensor
    noise. Measured: ss_error 8-26x lower than C(s) alone on the same rig (docs/results.md, "Beyond
    the paper: the other nonlinearities it claims to handle")."""
    proposed, baseline = headless_reports[name], headless_reports[f"{name}_baseline"]
    assert proposed["finite"] and baseline["finite"]
    assert proposed["ss_error"] * 3 <= baseline["ss_error"]
    assert proposed["rms_vs_nominal"] * 3 <= baseline["rms_vs_nominal"]


def test_runs_are_deterministic():
    a = closed_loop.run(scenarios.get("proposed"), 2.0)
    b = closed_loop.run(scenarios.get("proposed"), 2.0)
    for column in closed_loop.COLUMNS:
        assert np.array_equal(a[column], b[column]), column


def test_the_results_table_is_what_the_loop_gives(headless_reports):
    """docs/results.md, "Section V" quotes `rig paper`'s metrics.md; graph and headless runs agree to the bit,
    so a fresh headless run must give the same cells, but on the rows marked as depending on rounding
    (ROUNDING_MARK: no_dc; the same code gives other digits on another machine)."""
    from pathlib import Path

    from aofc_rig import paper

    readme = (Path(__file__).resolve().parents[2] / "docs" / "results.md").read_text()
    quoted = readme.split("<!-- results-table -->\n")[1].split("<!-- /results-table -->")[0]
    fresh = paper.table({name: json_safe(r) for name, r in headless_reports.items()})

    def cells(text: str) -> dict[str, list[str]]:
        return {row.split("|")[1].strip(): row.split("|")[3:] for row in text.strip().splitlines()[2:]}

    loose = {name.removesuffix(paper.ROUNDING_MARK) for name in cells(quoted) if name.endswith(paper.ROUNDING_MARK)}
    assert loose == {"no_dc"}  # what the firmness probe finds (tests/unit/test_firmness.py)
    assert {name.removesuffix(paper.ROUNDING_MARK) for name in cells(quoted)} == set(cells(fresh))
    for name, row in cells(fresh).items():
        if name not in loose:
            assert cells(quoted)[name] == row, name
