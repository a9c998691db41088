"""`rig sweep` as a user runs it: the table, the JSON and the figure it writes (the sweep's
parts: tests/unit/test_sweep.py)."""
import json

from support import run_process


def test_sweep_runs_and_writes_its_table(rig_exe, tmp_path):
    out = run_process([rig_exe, "sweep", "--runs", "4", "--seed", "3", "--duration", "5", "--out", str(tmp_path)],
                      timeout=300)
    assert out.returncode == 0, out.stderr
    table = (tmp_path / "sweep.md").read_text()
    assert "| baseline | 4 |" in table and "| proposed | 4 |" in table and table.split("\n\n")[1] in out.stdout
    document = json.loads((tmp_path / "sweep.json").read_text())
    assert document["seed"] == 3 and len(document["runs"]) == 8
    assert {r["scheme"] for r in document["runs"]} == {"baseline", "proposed"}
    assert (tmp_path / "sweep.png").stat().st_size > 20_000
