"""Both Lichtblick builds on a lockstep `rig sim --record` run with the bridge as `--live` starts it,
opened before the bridge starts (the app retries its connection): the app's clock is the
simulation's (the bridge's time capability), and the Diagnostics panel shows the four loop nodes OK. Then the run's bag,
served with HTTP range requests and opened as a remote file, played: its plots draw."""
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
import viewers
from viewers import LOOP_ROWS, PLOTS, wait_for_values

from aofc_rig.graph import bridge as live
from support import Processes

BIN = Path(sys.executable).parent
DURATION_S = 10
"""[s] The run: ten statuses of each loop node."""
REAL_TIME_FACTOR = 1.0
"""The run's pace: at most one simulated second a wall second, so that it lasts at least 10 s on a
machine of any speed, time for the bridge to discover it (unpaced, a 10-s run ended before the bridge
had heard it, on the host of 2026-12-25 04:00: every clock reading 0.0)."""
pytestmark = pytest.mark.timeout(1800)
"""The fixture's run feeds two tabs that render all along: at a quarter of this machine's speed a 30-s
run's fixture took 551 s, and once more than pytest.ini's 600 s (the tabs' renderers take most of the
CPU there)."""
LAST_TICK_S = DURATION_S - 0.1
"""[s] A clock past this has reached the run's last tick (the bridge sends one time per 10 ms of it)."""


class Watched:
    """What each tab showed during the run: its clock readings [s], and whether it saw every loop
    node OK at once."""

    def __init__(self) -> None:
        self.clocks: list[float] = []
        self.loop_ok = False
        self.rows: dict = {}


@pytest.fixture(scope="module")
def lockstep(tmp_path_factory, sites, browser):
    """(run's JSON, bag folder, {Viewer: Watched})."""
    folder = tmp_path_factory.mktemp("lockstep")
    port = viewers.free_port()
    apps = {viewer: viewers.open_app(browser, sites[viewer].live(f"ws://127.0.0.1:{port}"))
            for viewer in viewers.VIEWERS}
    procs = Processes()
    try:
        for app in apps.values():  # the layout is up (the app has no connection yet)
            app.panel("Plot!1").wait_for(timeout=viewers.LOAD_TIMEOUT_MS)
        # the bridge as `--live` starts it in lockstep, but in the test's process: it stays after the
        # run, so that an app that fell behind (8.5 s of the 30 once, beside other sessions) catches up
        with live.bridge(port, live.viewer_parameters(sim_time=True), echo=None):
            proc = procs.start([str(BIN / "rig"), "sim", "--duration", str(DURATION_S), "--real-time-factor",
                                str(REAL_TIME_FACTOR), "--record", str(folder / "bag"), "--json"],
                               stdout=subprocess.PIPE, stderr=(folder / "sim.log").open("w"), text=True)
            watched = {viewer: Watched() for viewer in apps}
            while proc.poll() is None:
                look(apps, watched)
            # and after it, until each tab has shown the last tick and the loop nodes OK: a tab may draw
            # what the bridge sent it seconds after the run's end
            deadline = time.monotonic() + viewers.WAIT_S
            while time.monotonic() < deadline and not all(max(seen.clocks, default=0) > LAST_TICK_S and seen.loop_ok
                                                          for seen in watched.values()):
                look(apps, watched)
        out, _ = proc.communicate(timeout=60)
        assert proc.returncode == 0, (folder / "sim.log").read_text()[-2000:]
        yield json.loads(out), folder / "bag", watched
    finally:
        for app in apps.values():
            app.close()
        procs.end_all()


def look(apps: dict, watched: dict) -> None:
    """Each tab's clock, and its Diagnostics panel until it has shown every loop node OK."""
    for viewer, app in apps.items():
        seen = watched[viewer]
        if (clock := app.clock_s()) is not None:
            seen.clocks.append(clock)
        if not seen.loop_ok:
            shown = app.diagnostics()
            seen.rows = {row: shown.get(row) for row in LOOP_ROWS.values()}
            seen.loop_ok = all(level and level[0] == "OK" for level in seen.rows.values())


@pytest.mark.parametrize("viewer", viewers.VIEWERS, ids=lambda v: v.label)
def test_the_apps_clock_is_the_simulations(lockstep, viewer):
    """Every reading of the app's clock (its bar, polled with the Diagnostics panel through the run
    and after it until it reaches the run's end) is simulated time: within the run's 0..DURATION_S s,
    never the wall clock, never falling, and at the end the run's last tick. (The first reading
    comes when the poll first gets to it, 1-7 s into the run here: that the app's clock starts at 0
    is not shown.)"""
    _, _, watched = lockstep
    clocks = watched[viewer].clocks
    assert clocks, f"{viewer.label}: no clock in the app's bar during the run"
    assert all(0 <= c <= DURATION_S for c in clocks), (viewer.label, clocks[:5], clocks[-5:])
    assert clocks == sorted(clocks), viewer.label
    assert max(clocks) > LAST_TICK_S, (viewer.label, min(clocks), max(clocks))


@pytest.mark.parametrize("viewer", viewers.VIEWERS, ids=lambda v: v.label)
def test_the_diagnostics_panel_shows_the_four_loop_nodes_ok(lockstep, viewer):
    _, _, watched = lockstep
    assert watched[viewer].loop_ok, (viewer.label, watched[viewer].rows)


@pytest.mark.parametrize("viewer", viewers.VIEWERS, ids=lambda v: v.label)
def test_a_recorded_bag_opened_as_a_remote_file_plays_and_its_plots_draw(lockstep, sites, browser, viewer):
    _, bag, _ = lockstep
    (mcap,) = bag.glob("*.mcap")
    site = sites[viewer]
    site.files["/bag.mcap"] = mcap
    ranges = site.ranges
    app = viewers.open_app(browser, site.remote_file("/bag.mcap"))
    try:
        play = app.page.get_by_title("Play", exact=True)
        play.click(timeout=viewers.LOAD_TIMEOUT_MS)
        for panel, labels in PLOTS:
            wait_for_values(app, viewer, panel, labels)
        assert site.ranges > ranges, f"{viewer.label}: no range request for the bag"
    finally:
        app.close()
