"""`rig bag record`: `ros2 bag record`'s verb for any running graph, one started by hand included.

It starts recorder_node (rig_bag.recorder_node) as a process of its own at the recorder's
SCHED_FIFO priority (aofc_rig.graph.layouts.OBSERVER_PRIORITY, as a realtime process run starts
it), with the bag directory, the topics and the storage (preset, splits) as its parameters, and
waits for it. Ctrl-C or SIGTERM reach the recorder once, as SIGINT: it finishes the open file and
metadata.yaml and says what it wrote; its exit status is `rig bag record`'s. Should `rig` die
otherwise, SIGKILL included, the recorder gets SIGTERM (rig_common.lifeline) and finishes the bag."""
from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

from rig_common import lifeline, topics

EXECUTABLE = "recorder_node"


def topic_names(names: list[str], every: bool) -> str:
    """The recorder's ``topics`` parameter for the names given (a leading / optional) or, with
    ``every``, all rig topics; ValueError for neither or both, and for a name not a rig topic."""
    if every == bool(names):
        raise ValueError("give the topics to record, or --all (-a) for every rig topic, not both")
    text = ",".join(name.lstrip("/") for name in names)
    topics.chosen(text)
    return text


def command(out: Path, names: str, storage: dict[str, object], priority: int, sim_time: bool) -> list[str]:
    chosen = {"topics": names} if names else {}  # rcl refuses an empty -p value; none: every rig topic
    parameters = {"bag": str(out), **chosen, "rt_priority": priority, "use_sim_time": sim_time, **storage}
    args = [f"{name}:={str(value).lower() if isinstance(value, bool) else value}" for name, value in parameters.items()]
    return [str(Path(sys.executable).parent / EXECUTABLE), "--ros-args", *(a for arg in args for a in ("-p", arg))]


def new_folder(out: Path) -> Path:
    """``out``, or ValueError if it exists and is not an empty folder."""
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ValueError(f"-o {out}: exists and is not an empty folder (a bag goes into a new one)")
    return out


def record(out: Path, names: str, storage: dict[str, object], priority: int, sim_time: bool) -> int:
    """Run the recorder until it stops (Ctrl-C or SIGTERM, passed on once); its exit status."""
    # a session of its own: the terminal's Ctrl-C reaches it through us, once; and it ends with us
    recorder = lifeline.start(command(out, names, storage, priority, sim_time), stdin=subprocess.DEVNULL,
                              start_new_session=True)
    passed: list[int] = []

    def pass_on(signum, frame) -> None:
        if not passed and recorder.poll() is None:
            passed.append(signum)
            recorder.send_signal(signal.SIGINT)
    previous = {s: signal.signal(s, pass_on) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return recorder.wait()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if recorder.poll() is None:  # rig itself failed: the recorder must not outlive it
            recorder.send_signal(signal.SIGINT)
            recorder.wait()
