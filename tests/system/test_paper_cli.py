"""`rig paper` as a user runs it: its refusal of a folder a run has written (the runs themselves:
tests/graph/test_paper.py, whose fixture ``graph_paper`` gives the folder)."""
from support import run_process


def test_paper_refuses_an_output_folder_with_bags_in_it(rig_exe, graph_paper):
    out = run_process([rig_exe, "paper", "--out", str(graph_paper.out), "--scenario", "proposed",
                       "--duration", "0.1"], timeout=60)
    assert out.returncode == 2
    assert "exists" in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_paper_keeps_the_nodes_logs_in_a_file_and_prints_a_line_per_scenario(rig_exe, tmp_path):
    out = tmp_path / "paper"
    done = run_process([rig_exe, "paper", "--out", str(out), "--scenario", "proposed", "--duration", "0.2"],
                       timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "[INFO]" not in done.stderr and "[INFO]" not in done.stdout
    logged = "".join(path.read_text() for path in (out / "logs").iterdir())
    for node in ("reference_node", "aofc_node", "actuator_node", "pendulum_node"):
        assert f"[{node}]: started in lockstep" in logged and f"[{node}]: finished: samples" in logged, node
    assert [line.split()[:2] for line in done.stdout.splitlines() if line.startswith("proposed ")] == [
        ["proposed", "lockstep"]]
    assert f"logs:    {(out / 'logs').resolve()}" in done.stdout
