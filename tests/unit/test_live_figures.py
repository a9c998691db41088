"""`make live-figures`'s answers to what it cannot do, each one line and exit 2 before a browser
or a run starts, no picture written (the pictures themselves take a minute and more: made by hand,
docs/live-view.md#pictures)."""
import pytest

from aofc_rig import live_figures


def test_a_run_too_short_for_the_plots_window_is_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        live_figures.main(["--duration", "5", "--out", str(tmp_path / "figures")])
    err = capsys.readouterr().err.strip().splitlines()
    assert stop.value.code == 2
    assert err[-1].endswith("--duration 5: at least 20 s (the plots show the last 10)"), err
    assert not (tmp_path / "figures").exists()


def test_without_the_viewer_builds_it_says_which_and_where_to_get_them(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("RIG_VIEWERS", str(tmp_path))
    assert live_figures.main(["--out", str(tmp_path / "figures")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("live-figures: the viewer apps need lichtblick-1.28.1-web.tar.xz, "
                           f"lichtblick-1.19.0-web.tar.xz in {tmp_path}"), line
    assert "shared/viewers/README.md" in line
    assert not (tmp_path / "figures").exists()
