"""rig_container: several of the rig's nodes in one process, each its own node, one executor."""
import sys
from pathlib import Path

import pytest
import yaml

from aofc_rig.graph import container
from rig_common import nodes, params_file
from support import run_process

CONTAINER = str(Path(sys.executable).with_name(container.NAME))

LOOP = [name for name in nodes.RIG_NODES if nodes.BY_NAME[name].in_loop]


def test_the_loop_in_one_container_runs_to_its_end_and_every_node_finishes():
    """The four nodes by hand in one process, lockstep: the run ends with the plant's, and each
    node says so, with its own name."""
    done = run_process([CONTAINER, *LOOP, "--ros-args", "-p", "mode:=lockstep", "-p", "max_steps:=300"], timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    for name in LOOP:
        assert f"[{name}]: finished: samples" in done.stderr, name
    assert "[pendulum_node]: finished: samples 300," in done.stderr


def test_a_remap_prefixed_with_a_node_s_name_reaches_that_node_only(tmp_path):
    """The amplifier's input moved away: the controller, in the same process, keeps its own name
    for the command and finds no reader of it (its start-up times out first, a params-file section
    per node; the first node's run to end ends the process's)."""
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump({"aofc_node": {params_file.PARAMETERS_KEY: {"startup_timeout_s": 1.0}},
                                    "actuator_node": {params_file.PARAMETERS_KEY: {"startup_timeout_s": 30.0}}}))
    done = run_process([CONTAINER, "aofc_node", "actuator_node", "--ros-args", "--params-file", str(path),
                        "-r", "actuator_node:motor/command:=/lab/cmd"], timeout=60)
    assert done.returncode == 1
    failed = next(line for line in done.stderr.splitlines() if "start-up did not complete" in line)
    assert "[aofc_node]" in failed and "no subscriber on /motor/command" in failed, failed


@pytest.mark.parametrize("args, words", [
    (["plant"], "not rig nodes: ['plant']"),
    ([], "no node named"),
    (["aofc_node", "aofc_node"], "a node named twice"),
])
def test_a_bad_list_of_nodes_is_one_line_and_status_2(args, words):
    done = run_process([CONTAINER, *args], timeout=30)
    assert done.returncode == 2 and words in done.stderr and len(done.stderr.strip().splitlines()) == 1


def test_nodes_of_one_process_must_agree_on_its_scheduling(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump({"pendulum_node": {params_file.PARAMETERS_KEY: {"lock_memory": True}}}))
    done = run_process([CONTAINER, "pendulum_node", "actuator_node", "--ros-args", "--params-file", str(path)],
                       timeout=30)
    assert done.returncode == 2 and "share its scheduling" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_help_lists_the_nodes_or_a_node_s_parameters():
    listing = run_process([CONTAINER, "--help"], timeout=30)
    assert listing.returncode == 0 and "pendulum_node" in listing.stdout and "NODE" in listing.stdout
    one = run_process([CONTAINER, "actuator_node", "--help"], timeout=30)
    assert one.returncode == 0 and "timeout_ms" in one.stdout and "start_subscribers" in one.stdout
