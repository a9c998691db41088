"""Parameter changes at simulated times (`rig sim --set-at`): a lockstep run with them is the
headless run with them, bit for bit, every time; each takes effect at the first sample stamped
at or after its time, and the bag records it."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aofc_experiments import closed_loop, scenarios
from aofc_rig.graph import run as graph
from aofc_rig.graph.plan import with_changes

DURATION_S = 3.0
SETS = [["1.0", "aofc_node", "gamma_m", "2"], ["1.5", "reference_node", "amplitude", "0.5"]]
PERIOD_NS = 1_000_000


@pytest.fixture(scope="module")
def scheduled():
    return with_changes(scenarios.get("proposed"), SETS)


def test_a_lockstep_run_with_scheduled_sets_is_the_headless_one_bit_for_bit_every_time(scheduled, tmp_path):
    headless = closed_loop.run(scheduled, DURATION_S)
    plain = closed_loop.run(scenarios.get("proposed"), DURATION_S)
    t = headless["t"]
    # Γ_M acts in the NN's update of the sample stamped 1.0 s: its output is the same, the next one is not
    first = int(np.argmax(headless["u"] != plain["u"]))
    assert t[first] == pytest.approx(1.001, abs=1e-9), t[first]
    assert np.all(headless["y_d"][t >= 1.5] == 0.5 * plain["y_d"][t >= 1.5])
    for attempt in range(2):
        run = graph.run(scheduled, "lockstep", DURATION_S, record=tmp_path / f"bag{attempt}")
        for column in closed_loop.COLUMNS:
            assert np.array_equal(run.trajectory[column], headless[column]), (attempt, column)
    for bag in (tmp_path / "bag0", tmp_path / "bag1"):
        info = subprocess.run([str(Path(sys.executable).with_name("rig")), "bag", "info", str(bag), "--json"],
                              capture_output=True, text=True, timeout=60)
        recorded = json.loads(info.stdout)["parameters"]
        assert [c["value"] for c in recorded["/aofc_node"]["changes"] if c["name"] == "gamma_m"] == [2.0]
        assert [c["value"] for c in recorded["/reference_node"]["changes"] if c["name"] == "amplitude"] == [0.5]


@pytest.mark.parametrize("sets, words", [
    ([["1", "aofc_node", "c_pole", "0.1"]], "must be a lead compensator"),
    ([["1", "aofc_node", "dt", "0.002"]], "read-only"),
    ([["1", "pendulum_node", "J1", "0.1"]], "NODE must be one of aofc_node, reference_node"),
    ([["x", "aofc_node", "gamma_m", "1"]], "T must be a number"),
    ([["1", "aofc_node", "gama_m", "1"]], "'gama_m' is no settable parameter of aofc_node")])
def test_a_scheduled_set_the_node_would_refuse_is_refused_before_the_run(sets, words):
    with pytest.raises(ValueError, match=words):
        with_changes(scenarios.get("proposed"), sets)
