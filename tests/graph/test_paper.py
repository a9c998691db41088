"""`rig paper`: every scenario through the graph, metrics.json/md and the figures (the fixture
``graph_paper``: conftest.py; `rig paper` as a process: tests/system/test_paper_cli.py)."""
import json
import math

import matplotlib.image
import numpy as np

from aofc_experiments import metrics, plots, scenarios
from aofc_rig import paper
from rig_bag import reader
from support import PAPER_SHORT as SHORT

FIGURES = ["fig09_bode", "fig10_q_filter", *(spec.file for spec in plots.PANELS), "extra_nonlinearities"]


def test_every_scenario_runs_through_the_graph_with_finite_metrics(graph_paper):
    document = json.loads((graph_paper.out / "metrics.json").read_text())
    assert list(document) == list(scenarios.SCENARIOS)
    for name, report in document.items():
        assert set(metrics.KEYS) <= set(report), name
        assert report["finite"] is True, name
        assert report["mode"] == ("headless" if scenarios.get(name).nominal else "lockstep"), name
        for key in ("rms_track", "rms_model", "rms_phi", "max_abs_u"):
            assert math.isfinite(report[key]), (name, key)


def test_graph_runs_are_recorded_one_bag_each(graph_paper):
    steps = int(SHORT * 1000)
    for name, report in graph_paper.reports.items():
        bag = graph_paper.out / "bags" / name
        if scenarios.get(name).nominal:
            assert not bag.exists()
            continue
        info = reader.read_info(bag)
        applied = [m.publish_time for _, _, m in reader.iter_messages(info, topics=["/motor/applied"])]
        assert len(set(applied)) == steps, name  # every sample's answer (and a resent one again, on a loaded host)
        assert report["bag"] == str(bag.resolve())


def test_headless_gives_the_same_metrics(graph_paper, tmp_path):
    headless = paper.run(tmp_path, headless=True, duration=SHORT)
    for name, report in headless.reports.items():
        assert report["mode"] == "headless"
        for key in metrics.KEYS:
            assert report[key] == graph_paper.reports[name][key], (name, key)


def test_metrics_table_has_a_row_per_scenario(graph_paper):
    shown = [key for key, _ in paper.COLUMNS + paper.PHI_COLUMNS]
    assert sorted(shown + ["bounded"]) == sorted(metrics.KEYS)  # a column per metric, none twice (finite's
    # column says bounded, diverged or NO)
    text = (graph_paper.out / "metrics.md").read_text()
    main, phi = (t.strip().splitlines() for t in text.split("Where Φ is tracked:")[:2])
    for rows, columns in ((main, paper.COLUMNS), (phi, paper.PHI_COLUMNS)):
        assert len(rows) == 2 + len(scenarios.SCENARIOS)
        assert rows[2].startswith("| nominal | headless |")
        assert all(row.count("|") == 3 + len(columns) for row in rows)
    loose = [r["firm"] for r in graph_paper.reports.values()]
    assert ("‡ These numbers depend on rounding" in text) == (not all(loose))


def test_every_figure_is_a_sensible_png_and_not_blank(graph_paper):
    assert sorted(p.stem for p in graph_paper.figures) == sorted(FIGURES)
    for stem in FIGURES:
        path = graph_paper.out / f"{stem}.png"
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", stem
        assert 20_000 < path.stat().st_size < 2_000_000, stem
        pixels = matplotlib.image.imread(path)[..., :3]
        assert pixels.shape[0] >= 400 and pixels.shape[1] >= 800, stem
        assert pixels.std() > 0.05, f"{stem} looks blank"
        # curves, not only axes and legend: > 0.3% of the pixels coloured (a legend alone has ~0.05%)
        colour = pixels.max(axis=2) - pixels.min(axis=2)
        assert np.mean(colour > 0.2) > 0.003, f"{stem} has no coloured curves"
