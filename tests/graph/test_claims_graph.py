"""The paper's claims of Section V through the node graph in lockstep: the tests of section_v.py
(on the headless loop: tests/unit/test_claims.py), here on the graph's reports."""

import pytest

from aofc_experiments import scenarios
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

CLAIMED = ("nominal", "baseline", "proposed", "no_nn", "large_ch", "large_no_ch")
"""The scenarios the paper's claims below are about (no_dc's numbers are chaotic: docs/results.md)."""


@pytest.fixture(scope="module")
def graph_reports():
    """The claimed scenarios through the four nodes in one executor (the nominal loop has no rig)."""
    return printed({name: sim.evaluate(scenarios.get(name),
                                             mode="headless" if name == "nominal" else "lockstep")[1]
                   for name in CLAIMED})


@pytest.fixture
def reports(graph_reports):
    """The reports the claims of section_v.py are tests of: the graph's."""
    return graph_reports
