"""`make live-figures`: docs/figures/live_lichtblick.png, the layout in Lichtblick 1.28.1 (the
newest build, tests/viewers.py) on a real lockstep `rig sim --live` run, taken when the app's
clock (the simulation's) passes FRAME_S: the same run (lockstep is bit-identical) framed at the
same simulated time, up to the moments the capture itself takes."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import viewers

BIN = Path(sys.executable).parent
OUT = viewers.REPO / "docs" / "figures" / "live_lichtblick.png"
DURATION_S = 20
FRAME_S = 15.0
"""[s] of simulated time at which the picture is taken: the plots' 10-s window then holds one
and a half periods of the 0.2-Hz square wave."""


def main() -> int:
    missing = viewers.missing_builds()
    if missing or viewers.chromium() is None:
        print(missing or "live-figures needs Debian's chromium: `make browser` installs it", file=sys.stderr)
        return 2
    from playwright.sync_api import sync_playwright

    from support import wait_for

    port = viewers.free_port()
    site = viewers.Site(viewers.unpacked(viewers.NEWEST))
    sim = None
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=viewers.chromium(),
                                                 args=list(viewers.CHROMIUM_ARGS))
            try:
                app = viewers.open_app(browser, site.live(f"ws://127.0.0.1:{port}"))
                app.panel("Plot!1").wait_for()
                sim = subprocess.Popen([str(BIN / "rig"), "sim", "--duration", str(DURATION_S), "--live", str(port)],
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                wait_for(lambda: (app.clock_s() or 0) >= FRAME_S, f"the app's clock at {FRAME_S} s", 300)
                taken_at = app.clock_s()
                viewers.screenshot(app.page, OUT)
                print(f"wrote {OUT} (the app's clock {taken_at:.3f} s of simulated time)")
            finally:
                browser.close()
    finally:
        site.close()
        if sim is not None:
            sim.terminate()
            sim.wait(timeout=60)
    return 0


if __name__ == "__main__":
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 200))  # a graph of its own, as the tests have
    sys.exit(main())
