"""The paper's claims of Section V, on the headless loop and through the node graph in
lockstep (20-s runs, margins not tuned); and the claims beyond the paper, headless."""
import subprocess
import sys

import numpy as np
import pytest

from aofc_rig import closed_loop, experiment, metrics, scenarios

CLAIMED = ("nominal", "baseline", "proposed", "no_nn", "large_ch", "large_no_ch")
"""The scenarios the paper's claims below are about (no_dc's numbers are chaotic: README)."""


def _print(table: dict) -> dict:
    print("\n" + " ".join(f"{k:>21s}" for k in ("scenario",) + metrics.KEYS[:-1]))
    for name, r in table.items():
        print(" ".join([f"{name:>21s}"] + [f"{r[k]:21.4g}" for k in metrics.KEYS[:-1]]))
    return table


@pytest.fixture(scope="module")
def headless_reports():
    return _print({name: experiment.evaluate(s)[1] for name, s in scenarios.SCENARIOS.items()})


@pytest.fixture(scope="module")
def graph_reports():
    """The claimed scenarios through the four nodes in one executor (the nominal loop has no rig)."""
    return _print({name: experiment.evaluate(scenarios.get(name),
                                             mode="headless" if name == "nominal" else "lockstep")[1]
                   for name in CLAIMED})


@pytest.fixture(params=["headless", "lockstep"])
def reports(request):
    return request.getfixturevalue(f"{'headless' if request.param == 'headless' else 'graph'}_reports")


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
    traj, _ = experiment.evaluate(scenarios.get("proposed"))
    late = traj["t"] >= 5.0
    corr = np.corrcoef(traj["phi"][late], traj["u_nn"][late])[0, 1]
    assert corr > 0.5


@pytest.mark.parametrize("name", ["backlash", "hysteresis", "rate_limit", "sensor_noise"])
def test_the_scheme_also_handles_the_nonlinearities_the_paper_only_names(headless_reports, name):
    """Section I claims "dead zone, backlash, hysteresis and saturation"; Fig. 2 names sensor
    noise. Measured: ss_error 8-26x lower than C(s) alone on the same rig (README, "Beyond")."""
    proposed, baseline = headless_reports[name], headless_reports[f"{name}_baseline"]
    assert proposed["finite"] and baseline["finite"]
    assert proposed["ss_error"] * 3 <= baseline["ss_error"]
    assert proposed["rms_vs_nominal"] * 3 <= baseline["rms_vs_nominal"]


def test_runs_are_deterministic():
    a = closed_loop.run(scenarios.get("proposed"), 2.0)
    b = closed_loop.run(scenarios.get("proposed"), 2.0)
    for column in closed_loop.COLUMNS:
        assert np.array_equal(a[column], b[column]), column


@pytest.mark.process
def test_the_science_core_does_not_import_ros():
    code = ("import sys, aofc_rig.closed_loop, aofc_rig.metrics, aofc_rig.analysis, aofc_controller.controller, "
            "pendulum_sim.plant, pendulum_sim.actuator, pendulum_sim.rig, reference_gen.reference, "
            "rig_common.schema, rig_common.lockstep, rig_common.health; "
            "sys.exit(int(any(m.split('.')[0] in ('rclpy', 'rosidl_runtime_py') for m in sys.modules)))")
    assert subprocess.run([sys.executable, "-c", code], timeout=120).returncode == 0


def test_the_readme_results_table_is_what_the_loop_gives(headless_reports):
    """README "Results" quotes `rig paper`'s metrics.md; graph and headless runs agree to the bit,
    so a fresh headless run must give the same cells (no_dc excepted: chaotic, see README)."""
    from pathlib import Path

    from aofc_rig import paper

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    quoted = readme.split("<!-- results-table -->\n")[1].split("<!-- /results-table -->")[0]
    fresh = paper.table({name: experiment.json_safe(r) for name, r in headless_reports.items()})

    def cells(text: str) -> dict[str, list[str]]:
        return {row.split("|")[1].strip(): row.split("|")[3:] for row in text.strip().splitlines()[2:]}

    assert set(cells(quoted)) == set(cells(fresh))
    for name, row in cells(fresh).items():
        if name != "no_dc":
            assert cells(quoted)[name] == row, name
