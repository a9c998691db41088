"""`make live-figures` (`python -m aofc_rig.live_figures`): docs/figures/live_<viewer>.png, the
live view as a user sees it in each Lichtblick build (aofc_rig.viewer_apps), from a real lockstep
run: `rig sim` and the bridge as `--live` starts it, in a process of its own that stays after the
run, so that each app's clock stops at the run's last tick and its plots keep their last 10 s of
simulated time (the same span every time; the axis counts from the moment the app connected, so
its numbers differ). Each tab is opened once the loop has closed: its Parameters panel lists the
nodes that answered the bridge when it connected (in lockstep the loop nodes are busy: in 3 of 4
tries each version got the bridge's own only). What each picture must show is checked in the
app before it is taken; a check that fails is one line and exit 1, with the tabs' pictures in a
temporary folder, and no picture is written."""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from aofc_rig import viewer_apps as apps
from aofc_rig.configs import source_root
from aofc_rig.graph import bridge as live, composition
from rig_common import dds, lifeline

DURATION_S = 60.0
"""[s] of simulated time: long enough for both tabs to load and connect before the last 10 s
(measured: both loaded in 7 s quiet, 51 s under load; lockstep ran 2.4x faster than real time quiet,
0.75x under load)."""
LOOP_CLOSED = re.compile(r"\[pendulum_node\]: loop closed")
"""The run's line that its loop closed (the plant's first applied voltage): every loop node is up."""
FIGURE = "live_{label}.png"
PAUSE_S = 0.2
"""[s] between two looks at the apps while the run goes."""


def figures_folder() -> Path:
    return source_root().parent / "docs" / "figures"


def parse(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m aofc_rig.live_figures", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=None, help="the folder of the pictures (default docs/figures)")
    parser.add_argument("--duration", type=float, default=DURATION_S, metavar="S",
                        help=f"the lockstep run's simulated seconds (default {DURATION_S:g}; at least 20)")
    args = parser.parse_args(argv)
    if args.duration < 20:
        parser.error(f"--duration {args.duration:g}: at least 20 s (the plots show the last 10)")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse(argv)
    missing = apps.missing_builds() or (apps.MISSING_BROWSER if apps.chromium() is None else None)
    if missing:
        print(f"live-figures: {missing}", file=sys.stderr)
        return 2
    os.environ[dds.RANGE_ENV] = "LOCALHOST"  # as rig keeps a graph on this host
    out = args.out or figures_folder()
    out.mkdir(parents=True, exist_ok=True)
    try:
        written = pictures(out, args.duration)
    except RuntimeError as error:
        print(f"live-figures: {error}", file=sys.stderr)
        return 1
    for path in written:
        print(path)
    return 0


def pictures(out: Path, duration_s: float) -> list[Path]:
    """Each viewer's picture of one lockstep run, in ``out``."""
    sites = {viewer: apps.Site(apps.unpacked(viewer)) for viewer in apps.VIEWERS}
    log = Path(tempfile.mkdtemp(prefix="live-figures-")) / "sim.log"
    run = None
    try:
        with apps.browser() as browser, live.bridge(0, live.viewer_parameters(sim_time=True), echo=None) as bridge:
            run = lifeline.start([str(Path(sys.executable).parent / "rig"), "sim", "--duration", f"{duration_s:g}"],
                                 stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=log.open("w"))
            wait(lambda: LOOP_CLOSED.search(log.read_text()) or run.poll() is not None, "the run's loop to close",
                 apps.WAIT_S)
            if run.poll() is not None:
                raise RuntimeError(f"the run ended before its loop closed: {log.read_text()[-500:]}")
            tabs = {viewer: apps.open_app(browser, sites[viewer].live(bridge.url)) for viewer in apps.VIEWERS}
            try:
                return pictures_at_end(run, tabs, out, duration_s, log)
            except RuntimeError as error:
                for viewer, app in tabs.items():
                    apps.screenshot(app.page, log.with_name(f"{viewer.label}.png"))
                raise RuntimeError(f"{error} (the tabs as they were: {log.parent})") from None
    finally:
        if run is not None:
            composition.stop([run])
        for site in sites.values():
            site.close()


def pictures_at_end(run, tabs: dict, out: Path, duration_s: float, log: Path) -> list[Path]:
    """Each tab's picture once the run has ended, if every tab connected in time for the last 10 s
    and shows what it should (none written otherwise)."""
    first = watch(run, tabs)
    if run.returncode != 0:
        raise RuntimeError(f"rig sim exited {run.returncode}: {log.read_text()[-500:]}")
    for viewer, first_s in first.items():
        if first_s is None or first_s > duration_s - 10:
            raise RuntimeError(f"{viewer.label} connected at {first_s} s of the run's {duration_s:g}: too "
                               "late for its plots' last 10 s (give a longer --duration)")
    for viewer, app in tabs.items():
        check(app, viewer, duration_s)
    written = []
    for viewer, app in tabs.items():
        path = apps.screenshot(app.page, out / FIGURE.format(label=viewer.label))
        if path is None:
            raise RuntimeError(f"{viewer.label}: the page gave no picture")
        written.append(path)
    return written


def watch(run, tabs: dict) -> dict:
    """{Viewer: the first time its clock showed [s of the run], None if never} once the run has ended."""
    first = dict.fromkeys(tabs)
    while run.poll() is None:
        for viewer, app in tabs.items():
            if first[viewer] is None:
                first[viewer] = app.clock_s()
        time.sleep(PAUSE_S)
    return first


def check(app: apps.App, viewer: apps.Viewer, duration_s: float) -> None:
    """Wait until ``app`` shows what a user should see at the run's end: its clock at the run's
    last tick, a number for every series of every plot, the four loop nodes OK in the Diagnostics
    panel, a line of each loop node in the Log panel, a parameter in the Parameters panel."""
    wait(lambda: (app.clock_s() or 0) > duration_s - 0.1, f"{viewer.label}: its clock at the run's end", apps.WAIT_S)
    app.page.mouse.move(0, 0)  # off the plots: no cursor line, no tooltip
    for panel, labels in apps.PLOTS:
        wait(lambda panel=panel, labels=labels: app.legend_numbers(panel, labels, hover=False),
             lambda panel=panel, labels=labels: f"{viewer.label} {panel}: a value for each of {labels}; the "
                                                f"legend shows {app.legend_values(panel, labels, False)}", apps.WAIT_S)
    wait(lambda: all(app.diagnostics().get(row, ("",))[0] == "OK" for row in apps.LOOP_ROWS.values()),
         lambda: f"{viewer.label}: the loop nodes OK in the Diagnostics panel; it shows {app.diagnostics()}",
         apps.WAIT_S)
    log = app.text("RosOut!6")
    silent = [node for node in apps.LOOP_NODES if f"[{node}]:" not in log]
    if silent:
        raise RuntimeError(f"{viewer.label}: no line of {silent} in the Log panel")
    if not app.panel("Parameters!7").locator('[title^="/"]').count():
        raise RuntimeError(f"{viewer.label}: the Parameters panel lists no parameter")


def wait(condition, what, timeout_s: float):
    """``condition()``'s first true value, looked at every PAUSE_S; RuntimeError naming ``what`` (a
    string, or a callable giving one) if none came within ``timeout_s`` seconds of wall time."""
    deadline = time.monotonic() + timeout_s
    while not (result := condition()):
        if time.monotonic() > deadline:
            raise RuntimeError(f"timed out after {timeout_s:g} s waiting for {what() if callable(what) else what}")
        time.sleep(PAUSE_S)
    return result


if __name__ == "__main__":
    sys.exit(main())
