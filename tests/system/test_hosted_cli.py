"""Hosted controllers from the command line: each failure is one line, `rig paper --controller` and
`rig controller list` (the node graph's paths: tests/graph/test_hosted_graph.py)."""
import json

import pytest

from support import BIN, run_process


@pytest.mark.parametrize("args, said", [
    ([str(BIN / "aofc_node"), "--ros-args", "-p", "controller:=pdi"],
     "aofc_node: error: no controller named 'pdi'; installed: aofc, dob, pid (or give module:Class)"),
    ([str(BIN / "controller_node"), "--ros-args", "-p", "controller:=pid", "-p", "u_lim_hat:=0.05"],
     "controller_node: error: controller 'pid' refuses its parameters: PidParams: u_lim_hat (0.05 V) must exceed "
     "dead_zone_hat (0.1 V)"),
    ([str(BIN / "rig"), "sim", "--headless", "--controller", "pdi"],
     "rig: error: no controller named 'pdi'; installed: aofc, dob, pid (or give module:Class)"),
    ([str(BIN / "rig"), "sim", "--headless", "--controller", "hosted_examples:Missing"],
     "rig: error: controller 'hosted_examples:Missing': "),
])
def test_a_wrong_controller_or_refused_parameters_is_one_line(args, said):
    done = run_process(args, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(said), done.stderr


def test_rig_paper_runs_a_hosted_controller(tmp_path):
    done = run_process([str(BIN / "rig"), "paper", "--headless", "--controller", "pid", "--scenario", "nominal",
                        "proposed", "--duration", "2", "--out", str(tmp_path / "out")], timeout=300)
    assert done.returncode == 0, done.stderr
    reports = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert reports["proposed"]["controller"] == "pid" and "controller" not in reports["nominal"]
    assert reports["proposed"]["rms_model"] is None and reports["proposed"]["finite"]


def test_rig_controller_list_names_the_shipped_ones():
    done = run_process([str(BIN / "rig"), "controller", "list"], timeout=60)
    assert done.returncode == 0
    assert [line.split()[0] for line in done.stdout.splitlines()][:3] == ["aofc", "dob", "pid"]


def test_a_template_made_controller_builds_installs_and_runs_through_rig_sim(tmp_path):
    """`rig controller new`, the package built into a wheel (pip, build isolation from the configured
    index) and installed into a folder of its own that PYTHONPATH adds (not this venv): found by its
    entry point, lockstep equal to headless, and its own test passes."""
    import os

    done = run_process([str(BIN / "rig"), "controller", "new", "my_pd", str(tmp_path)], timeout=60)
    assert done.returncode == 0, done.stderr
    python = str(BIN / "python")
    built = run_process([python, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(tmp_path / "dist"),
                         str(tmp_path / "my_pd")], timeout=300)
    assert built.returncode == 0, built.stderr
    wheel = next((tmp_path / "dist").glob("my_pd-*.whl"))
    installed = run_process([python, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(tmp_path / "site"),
                             str(wheel)], timeout=300)
    assert installed.returncode == 0, installed.stderr
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "site")}
    reports = []
    for mode in (["--headless"], ["--mode", "lockstep"]):
        ran = run_process([str(BIN / "rig"), "sim", "--controller", "my_pd", "--duration", "1", "--json", *mode],
                          timeout=300, env=env)
        assert ran.returncode == 0, ran.stderr
        reports.append(json.loads(ran.stdout))
    headless, lockstep = ({k: v for k, v in r.items() if k not in ("mode", "wall_s", "messages")} for r in reports)
    assert headless == lockstep and headless["controller"] == "my_pd"
    own = run_process([python, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-c", os.devnull,
                       str(tmp_path / "my_pd" / "test")], timeout=300, env=env)
    assert own.returncode == 0, own.stdout + own.stderr


@pytest.mark.parametrize("name", ["aofc", "dob", "pid"])
def test_lockstep_as_node_processes_equals_the_headless_loop_for_each_shipped_controller(name):
    """The controller slot as a process of its own (`rig sim --processes`, layout 4: one node each)."""
    import numpy as np

    from aofc_experiments import closed_loop, scenarios
    from aofc_rig.graph import run as graph

    scenario = scenarios.with_controller(scenarios.get("proposed"), name)
    run, headless = graph.run(scenario, "lockstep", 1.0, processes=True, layout=4), closed_loop.run(scenario, 1.0)
    assert len(run.trajectory) == len(headless) == 1000
    for column in closed_loop.COLUMNS:
        assert np.array_equal(run.trajectory[column], headless[column], equal_nan=True), column
