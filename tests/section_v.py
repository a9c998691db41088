"""The paper's claims of Section V, as tests of a loop's reports (the fixture ``reports``: a
report per scenario of 20-s runs, margins not tuned), written once for two loops:
tests/unit/test_claims.py collects them on the headless loop, tests/graph/test_claims_graph.py
through the node graph in lockstep (each module imports them and defines ``reports``)."""
import numpy as np
import pytest

from aofc_experiments import metrics, scenarios
from aofc_rig import sim


def printed(table: dict) -> dict:
    """``table`` (reports by scenario), printed as a table of its metrics (`pytest -s` shows it)."""
    print("\n" + " ".join(f"{k:>21s}" for k in ("scenario",) + metrics.KEYS[:-1]))
    for name, r in table.items():
        print(" ".join([f"{name:>21s}"] + [f"{r[k]:21.4g}" for k in metrics.KEYS[:-1]]))
    return table


def test_every_scenario_reports_every_metric_and_stays_finite(reports):
    for name, r in reports.items():
        assert set(metrics.KEYS) <= set(r), name
        assert r["finite"], name
        assert r["duration_s"] == pytest.approx(scenarios.DEFAULT_DURATION)


def test_baseline_has_a_large_steady_state_error(reports):
    """Fig. 11a: C(s) alone stalls in the dead zone and friction, far from y_d."""
    assert reports["baseline"]["ss_error"] > 0.3
    assert reports["baseline"]["ss_error"] > 20 * reports["nominal"]["ss_error"]


def test_proposed_cuts_the_steady_state_error_at_least_threefold(reports):
    """Fig. 11b."""
    assert reports["proposed"]["ss_error"] * 3 <= reports["baseline"]["ss_error"]
    assert reports["proposed"]["rms_vs_nominal"] * 3 <= reports["baseline"]["rms_vs_nominal"]


def test_without_the_nn_model_and_plant_stay_apart(reports):
    """Fig. 13a: y_m and y do not converge without u_nn."""
    assert reports["no_nn"]["rms_model"] >= 2 * reports["proposed"]["rms_model"]


def test_hedging_keeps_the_model_with_the_plant_at_3_rad(reports):
    """Fig. 14a/b: without CH y_m and y deviate significantly."""
    assert reports["large_no_ch"]["rms_model"] >= 5 * reports["large_ch"]["rms_model"]
    assert reports["large_ch"]["sat_fraction"] > 0.05  # the 3-rad run does saturate


def test_the_nn_tracks_the_modelling_error(reports):
    """Fig. 12b: u_nn follows Φ; what it leaves is below Φ itself."""
    r = reports["proposed"]
    assert r["rms_phi_err"] < 0.9 * r["rms_phi"]
    traj, _ = sim.evaluate(scenarios.get("proposed"))
    late = traj["t"] >= 5.0
    corr = np.corrcoef(traj["phi"][late], traj["u_nn"][late])[0, 1]
    assert corr > 0.5
