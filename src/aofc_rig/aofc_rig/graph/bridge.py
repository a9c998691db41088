"""`--live [PORT]` of `rig sim` and `rig bag play`: the Foxglove bridge (rig_foxglove's
foxglove_node) in a process of its own, never in a loop process, for as long as the run lasts."""
from __future__ import annotations

import re
import subprocess
import sys
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from aofc_rig.graph import composition
from rig_common import lifeline

READY_TIMEOUT_S = 20.0
"""Wall time for the bridge to listen (a first start imports the SDK and rclpy)."""
VIEWER_RATE_HZ = 50.0
"""The bridge's max_rate_hz under `--live`: each 1-kHz channel at 50 messages a second of wall
time, below the 60 Hz over which Lichtblick raises "High frequency topics detected", and what the
app keeps up with on 2 cores (at 1 kHz it fell behind: docs/live-view.md, "Which viewers, and what
was checked").
/diagnostics, /parameter_events and /rosout go whole; a client wanting every sample sets
/foxglove_node.max_rate_hz to 0 from its Parameters panel."""
SERVING = re.compile(r"(?<=serving )ws://\S+:\d+")
"""The URL in the bridge's log line that it listens (rig_foxglove.foxglove_node)."""


class Bridge:
    """A running bridge process: its ``url`` and its output so far (``lines``), echoed to ``echo``
    from the moment it listens (a bridge that fails to start says why in the error instead)."""

    def __init__(self, args: list[str], echo) -> None:
        self.lines: list[str] = []
        self.url: str | None = None
        self._ready = threading.Event()
        self._echo = echo
        self.process = lifeline.start(args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True, bufsize=1)
        threading.Thread(target=self._follow, name="foxglove_node output", daemon=True).start()

    def _follow(self) -> None:
        for line in self.process.stdout:
            self.lines.append(line.rstrip("\n"))
            if self.url is None:
                found = SERVING.search(line)
                if found is None:
                    continue
                self.url = found.group(0)
                self._ready.set()
                pending = self.lines  # what it said while starting, now that it listens
            else:
                pending = self.lines[-1:]
            if self._echo is not None:
                print("\n".join(pending), file=self._echo, flush=True)
        self._ready.set()  # the process ended

    def wait_ready(self, timeout_s: float = READY_TIMEOUT_S) -> str:
        """The URL once the bridge listens; ValueError with the bridge's own last line if it exited
        (a bad parameter, a port in use), RuntimeError if it did not come up in time."""
        if not self._ready.wait(timeout_s):
            raise RuntimeError(f"foxglove_node did not listen within {timeout_s:g} s")
        if self.url is None:
            self.process.wait()
            last = self.lines[-1] if self.lines else "no message"
            raise ValueError(f"the Foxglove bridge did not start: {last}")
        return self.url


@contextmanager
def bridge(port: int, parameters: dict[str, object] | None = None,
           echo=sys.stderr) -> Iterator[Bridge]:
    """A bridge listening on ``port`` (0: any free port) with these further ROS parameters; its
    output goes to ``echo`` (None: kept in Bridge.lines only). Stopped on the way out."""
    arguments = {"port": port, **(parameters or {})}
    args = [str(Path(sys.executable).parent / "foxglove_node"), "--ros-args",
            *[a for k, v in arguments.items() for a in ("-p", f"{k}:={v}")]]
    running = Bridge(args, echo)
    try:
        running.wait_ready()
        yield running
    finally:
        composition.stop([running.process])


def viewer_parameters(sim_time: bool) -> dict[str, object]:
    """The bridge's parameters under `--live`: the viewer's rate, and the graph's simulated time
    when ``sim_time``."""
    return {"max_rate_hz": VIEWER_RATE_HZ, **({"use_sim_time": "true"} if sim_time else {})}


def connect_text(url: str, layout_file=None) -> str:
    """What a user does with the bridge, in one line (``layout_file``: the layout to import, default
    the shipped one, the paper's controller's)."""
    from rig_foxglove.layout import LAYOUT_FILE

    return (f"live: Foxglove -> Open connection -> Foxglove WebSocket -> {url}; layout to import: "
            f"{layout_file or LAYOUT_FILE}")
