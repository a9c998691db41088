"""Hosted controllers through the node graph in this process: lockstep is the headless loop to the
last bit for each shipped controller, a NaN answer leaves the node as 0 V, and realtime closes the loop."""
import numpy as np
import pytest

from aofc_experiments import closed_loop, scenarios
from aofc_rig.graph import run as graph
from rig_common import topics
from rig_controllers import registry

SHIPPED = ("aofc", "dob", "pid")


@pytest.mark.parametrize("name", SHIPPED)
def test_lockstep_equals_the_headless_loop_for_each_shipped_controller(name):
    assert name in registry.names()
    scenario = scenarios.with_controller(scenarios.get("proposed"), name)
    run, headless = graph.run(scenario, "lockstep", 1.0), closed_loop.run(scenario, 1.0)
    assert len(run.trajectory) == len(headless) == 1000
    for column in closed_loop.COLUMNS:
        assert np.array_equal(run.trajectory[column], headless[column], equal_nan=True), column
    assert np.isfinite(run.trajectory["u"]).all() and np.ptp(run.trajectory["y"]) > 0.1


def test_a_nan_answer_leaves_the_node_as_0_v_in_lockstep_as_headless():
    from hosted_examples import TurnsNaN

    scenario = scenarios.with_controller(scenarios.get("proposed"), "hosted_examples:TurnsNaN")
    run, headless = graph.run(scenario, "lockstep", 0.5), closed_loop.run(scenario, 0.5)
    u = run.trajectory["u"]
    assert np.array_equal(u, headless["u"])
    assert (u[:TurnsNaN.NAN_FROM] == 0.5).all() and (u[TurnsNaN.NAN_FROM:] == 0.0).all()
    assert np.isfinite(run.trajectory["g_u"]).all() and run.counts[topics.COMMAND.name] >= 500


def test_a_hosted_controller_closes_the_loop_in_realtime():
    run = graph.run(scenarios.with_controller(scenarios.get("proposed"), "pid"), "realtime", 2.0)
    assert run.samples == 2000 and len(run.trajectory) > 0
    assert np.all(np.isfinite(run.trajectory["u"])) and np.max(run.trajectory["y"]) > 0.3
    assert np.isnan(run.trajectory["u_nn"]).all()  # pid has no u_nn: its internals kept by its own names


def test_replay_controller_replays_the_controller_the_bag_s_node_hosted(tmp_path):
    from aofc_rig import replay
    from rig_bag import reader

    scenario = scenarios.with_controller(scenarios.get("proposed"), "pid")
    graph.run(scenario, "lockstep", 1.0, record=tmp_path / "bag")
    info = reader.read_info(tmp_path / "bag", verify=False)
    chosen = replay.replay_params(info, None)
    assert (chosen.controller, chosen.source, chosen.params) == ("pid", "bag", scenario.hosted.params)
    result = replay.replay(info, chosen)
    assert result["identical"] and result["compared"] == 1000 and result["controller"] == "pid"
    other = replay.replay(info, replay.replay_params(info, None, "dob"))
    assert other["differing"] > 0 and other["controller"] == "dob"


def test_a_redesign_of_a_hosted_controller_is_taken_at_its_sample_in_lockstep_as_headless():
    """`rig sim --set-at 0.5 aofc_node kp 2.0` for pid: the node's scheduled set goes through the
    hand-over (rig_common.parameter_changes), the headless loop redesigns at the same sample."""
    from aofc_rig.graph.plan import with_changes

    scenario = with_changes(scenarios.with_controller(scenarios.get("proposed"), "pid"),
                            [["0.5", "aofc_node", "kp", "2.0"]])
    run, headless = graph.run(scenario, "lockstep", 1.0), closed_loop.run(scenario, 1.0)
    unchanged = closed_loop.run(scenarios.with_controller(scenarios.get("proposed"), "pid"), 1.0)
    assert np.array_equal(run.trajectory["u"], headless["u"])
    differs = np.flatnonzero(headless["u"] != unchanged["u"])
    assert differs[0] == 500  # the sample stamped 0.5 s is the first with the new K_p


def test_a_set_a_hosted_design_refuses_is_refused_in_one_line():
    from aofc_rig.graph.plan import with_changes

    with pytest.raises(ValueError) as error:
        with_changes(scenarios.with_controller(scenarios.get("proposed"), "pid"), [["0.5", "aofc_node", "u_lim_hat",
                                                                                     "0.05"]])
    assert str(error.value).startswith("--set-at: u_lim_hat = 0.05 at 0.5 s refused: controller 'pid' refuses its "
                                       "parameters: PidParams: u_lim_hat (0.05 V) must exceed")
