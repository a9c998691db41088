"""Each Lichtblick build against a real `rig sim --mode realtime --processes` run of its own (the
default layout: the four loop nodes in one rig_container at SCHED_FIFO) and the bridge `--live`
starts, read as a user reads the app: its title, the panels' text and the Diagnostics panel's
colours. Every check names the version it failed in."""
import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import viewers
from viewers import LOOP_NODES, LOOP_ROWS, PLOTS, WAIT_S, wait_for_values

from aofc_rig.graph import bridge as live
from support import Processes, run_process, wait_for

BIN = Path(sys.executable).parent
RUN_S = 3600
"""[s] An upper bound on the run: the module ends it when done. Its six tests may take their timeouts
(600 s each) on a slow host: a 600-s run ended under the 1.19.0 module's last two tests in a CI of
2026-12-25 (the Log panel's test took 368 s), and they failed on a run that had gone."""
GAMMA_M = {viewers.NEWEST: "0.75", viewers.OLDER: "0.8"}
"""The value each version's Parameters panel gives /aofc_node.gamma_m (0.5 by default)."""
LIVE = ("OK", "WARN", "ERROR")
"""The levels of a row that is not stale."""
CLIENT = re.compile(r"client 127\.0\.0\.1:\d+ \((foxglove\.[a-z.0-9]+)\) as")
"""The front's line for each client (rig_foxglove.front), with the subprotocol it got."""


class Run:
    """The realtime run (``proc``, its output in ``log``) and the bridge the tab connects to."""

    def __init__(self, proc: subprocess.Popen, log: Path, bridge) -> None:
        self.proc, self.log, self.bridge, self.url = proc, log, bridge, bridge.url

    def text(self) -> str:
        return self.log.read_text()

    def protocols(self) -> list[str]:
        return CLIENT.findall("\n".join(self.bridge.lines))


@pytest.fixture(scope="module", params=viewers.VIEWERS, ids=lambda v: v.label)
def viewer(request) -> viewers.Viewer:
    """The version under test: each has a run and a tab of its own, one version after the other
    (two apps at once on 2 shared cores beside a realtime loop starve each other)."""
    return request.param


@pytest.fixture(scope="module")
def run(viewer, tmp_path_factory):
    """The run, and the bridge as `--live` starts it but in a process of the test's own: it stays
    when the loop's process is killed (a run ends with its loop, and `rig sim --live` with it)."""
    log = tmp_path_factory.mktemp("live") / "sim.log"
    procs = Processes()
    with live.bridge(0, live.viewer_parameters(sim_time=False), echo=None) as bridge:
        try:
            proc = procs.start([str(BIN / "rig"), "sim", "--mode", "realtime", "--processes", "--duration",
                                str(RUN_S)], stdout=subprocess.DEVNULL, stderr=log.open("w"))
            running = Run(proc, log, bridge)
            # the loop closed: samples flow
            assert run_process([str(BIN / "rig"), "topic", "echo", "/motor/command", "--once", "--timeout", "60"],
                               90).returncode == 0, running.text()[-2000:]
            yield running
        finally:
            procs.end_all()


@pytest.fixture(scope="module")
def tab(viewer, run, sites, browser):
    """A tab of ``viewer`` on the run, and the subprotocol its connection got (the run's first client)."""
    app = viewers.open_app(browser, sites[viewer].live(run.url))
    try:
        wait_for(run.protocols, f"{viewer.label}: a client on the bridge", WAIT_S)
        app.protocol = run.protocols()[0]
        yield app
    finally:
        app.close()


def test_the_app_connects_on_the_subprotocol_it_offers(tab, run, viewer):
    app = tab
    port = run.url.rsplit(":", 1)[1]
    wait_for(lambda: f"ws://127.0.0.1:{port} rig /foxglove_node" in app.title(),
             lambda: f"{viewer.label}: the title names the bridge; it is {app.title()!r}", WAIT_S)
    assert app.protocol == viewer.subprotocols[0], (viewer.label, app.protocol)


def test_every_series_of_every_plot_receives_data(tab, viewer):
    for panel, labels in PLOTS:
        wait_for_values(tab, viewer, panel, labels)


def loop_rows(app: viewers.App) -> dict[str, tuple[str, str]]:
    shown = app.diagnostics()
    return {node: shown.get(row, ("missing", "")) for node, row in LOOP_ROWS.items()}


def test_the_diagnostics_panel_shows_the_loop_nodes_reporting(tab, viewer):
    """Each loop node's row, fresh (not stale). Its level is the node's own verdict on its timing,
    which on 2 shared cores is sometimes WARN or ERROR (latency p99 over its limit): no level is
    asserted here; the lockstep run's rows are OK (test_lockstep_view.py)."""
    wait_for(lambda: all(level in LIVE for level, _ in loop_rows(tab).values()),
             lambda: f"{viewer.label}: the loop nodes' rows; the panel shows {loop_rows(tab)}", WAIT_S)
    assert set(tab.diagnostics()) >= {"rig_foxglove: foxglove_node: foxglove bridge", "rig_bag: recorder_node: bag"}


def start_up_lines(app: viewers.App) -> set[str]:
    """The loop nodes that the Log panel shows a start-up line of ("started in realtime")."""
    text = app.text("RosOut!6")
    return {node for node in LOOP_NODES if re.search(rf"\[{node}\]:\s*started in realtime", text)}


def test_the_log_panel_holds_the_start_up_lines_in_a_second_tab_and_after_a_reload(tab, viewer):
    """Each client gets the nodes' last /rosout lines when it subscribes, not only the first (the
    Log panel's search keeps the start-up lines in view: typed as a user types it)."""
    second = tab.second_tab()
    try:
        search_log(second, "started in")
        wait_for(lambda: start_up_lines(second) == set(LOOP_NODES),
                 lambda: f"{viewer.label}, a second tab: the start-up lines of {LOOP_NODES}; "
                         f"the Log panel shows {second.text('RosOut!6')[-1500:]!r}", WAIT_S)
        second.page.reload(timeout=viewers.LOAD_TIMEOUT_MS)
        search_log(second, "started in")  # 1.19.0 keeps no search term across a reload; 1.28.1 does
        wait_for(lambda: start_up_lines(second) == set(LOOP_NODES),
                 lambda: f"{viewer.label}, after a reload: the start-up lines of {LOOP_NODES}; "
                         f"the Log panel shows {second.text('RosOut!6')[-1500:]!r}", WAIT_S)
    finally:
        second.page.close()


def search_log(app: viewers.App, term: str) -> None:
    """``term`` typed into the Log panel's search, as a user filters the log."""
    search = app.panel("RosOut!6").get_by_placeholder("Search filter")
    search.fill(term)
    search.press("Enter")


def rig(*args: str) -> subprocess.CompletedProcess:
    return run_process([str(BIN / "rig"), *args], 60)


def test_a_gain_typed_in_the_parameters_panel_reaches_the_node_and_the_loop_runs_on(tab, viewer):
    app = tab
    row = app.panel("Parameters!7").locator('xpath=.//tr[.//*[@title="/aofc_node.gamma_m"]]')
    editor = row.locator("textarea")
    editor.click()
    editor.press("ControlOrMeta+a")
    editor.press_sequentially(GAMMA_M[viewer])
    row.get_by_label("Submit change").click()  # the panel's button beside a changed value
    wait_for(lambda: rig("param", "get", "/aofc_node", "gamma_m").stdout.strip()
             == f"Double value is: {GAMMA_M[viewer]}",
             lambda: f"{viewer.label}: gamma_m {GAMMA_M[viewer]} at the node; "
                     f"`rig param get`: {rig('param', 'get', '/aofc_node', 'gamma_m').stdout.strip()}", WAIT_S)
    # the loop runs on: two staleness periods of the app's clock later, no loop node is stale
    set_at = app.clock_s()
    stale_s = json.loads(viewers.LAYOUT.read_text())["configById"]["DiagnosticSummary!5"]["secondsUntilStale"]
    wait_for(lambda: (app.clock_s() or 0) >= set_at + 2 * stale_s, f"{viewer.label}: the app's clock", WAIT_S)
    assert all(level in LIVE for level, _ in loop_rows(app).values()), (viewer.label, loop_rows(app))


def test_a_killed_loop_process_goes_stale(tab, run, viewer):
    """The loop's process (the four nodes' rig_container) killed: the four rows go stale, the
    bridge's does not."""
    containers = [pid for pid in session(run.proc.pid) if b"rig_container" in Path(f"/proc/{pid}/cmdline").read_bytes()]
    assert len(containers) == 1, containers
    os.kill(containers[0], signal.SIGKILL)
    wait_for(lambda: all(level == "STALE" for level, _ in loop_rows(tab).values()),
             lambda: f"{viewer.label}: the loop nodes stale; the panel shows {loop_rows(tab)}", WAIT_S)
    assert tab.diagnostics()["rig_foxglove: foxglove_node: foxglove bridge"][0] in LIVE, tab.diagnostics()


def session(leader: int) -> list[int]:
    """The processes of ``leader``'s session (the run and every process it started)."""
    found = []
    for entry in Path("/proc").glob("[0-9]*"):
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[3]) == leader:
            found.append(int(entry.name))
    return found
