"""What the tests share besides fixtures (those are in conftest.py): the processes a test starts
and their ending, one wait on a condition, and the harness of nodes in one executor.
Importable as `support` from every tier (pytest.ini: `pythonpath = tests`)."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
"""The venv's bin folder: `rig`, the node executables, rig_container, colcon, dask."""
WAIT_S = 20.0
"""[s] of wall time for an event (a subscription matched, a frame, a log line) before a test fails."""
PAPER_SHORT = 2.0
"""[s] of the runs of the fixture ``graph_paper``: long enough for every signal to move, short enough for the suite."""
STUDY_SHORT_DURATIONS = (9.0, 9.0)
"""[s] of the fixture ``small_study``'s runs: about the shortest whose ss_error and extrema are defined (8.75 s)."""


def wait_for(condition, what, timeout_s: float = WAIT_S):
    """``condition()``'s first true value, polled every 10 ms; an AssertionError naming ``what``
    (a string, or a callable giving one: what was seen by the time it failed) if none came within
    ``timeout_s`` seconds."""
    deadline = time.monotonic() + timeout_s
    while not (result := condition()):
        assert time.monotonic() < deadline, \
            f"timed out after {timeout_s} s waiting for {what() if callable(what) else what}"
        time.sleep(0.01)
    return result


def end_process(proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 10.0, group: bool = False) -> int:
    """End ``proc`` whatever state it is in and return its exit status: ``sig``, up to ``timeout``
    seconds for it to exit, then SIGKILL and wait. Never raises for a process that is slow to go.
    ``group``: ``proc`` leads a process group of its own (``start_new_session=True``); SIGKILL
    what is left of that group once ``proc`` has exited (the processes it started and left behind)."""
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    if group:
        try:  # the group's id is not reused while any member lives
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:  # no member left
            pass
    return proc.returncode


def _stat(pid: int) -> list[str] | None:
    """The fields of /proc/<pid>/stat after "pid (comm)" (state first), None if there is no such process."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def _start_time(pid: int) -> str | None:
    """When process ``pid`` started (field 22 of /proc/<pid>/stat), None if there is no such process."""
    fields = _stat(pid)
    return None if fields is None else fields[19]


def children(pid: int) -> dict[int, str]:
    """The processes whose parent is ``pid``, each with its start time (a reused pid is not them)."""
    found = {}
    for entry in Path("/proc").glob("[0-9]*"):
        fields = _stat(int(entry.name))
        if fields is not None and int(fields[1]) == pid:
            found[int(entry.name)] = fields[19]
    return found


def descendants(pid: int, named: str) -> dict[int, str]:
    """The processes under ``pid`` (its children, theirs, ...) whose command line contains ``named``,
    each with its start time."""
    found, parents = {}, [pid]
    while parents:
        for child, started in children(parents.pop()).items():
            parents.append(child)
            try:
                if named.encode() in Path(f"/proc/{child}/cmdline").read_bytes():
                    found[child] = started
            except OSError:  # ended meanwhile
                pass
    return found


def running(pid: int, started_at: str) -> bool:
    """Whether the process ``pid`` that started at ``started_at`` still runs (a zombie does not)."""
    fields = _stat(pid)
    return fields is not None and fields[19] == started_at and fields[0] != "Z"


def _interruptible() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class Processes:
    """The OS processes one test starts, each leading a process group of its own. The fixture
    ``processes`` ends every one still running, with what it started, after the test, pass or fail."""

    def __init__(self) -> None:
        self.started: list[subprocess.Popen] = []
        self.running: list[subprocess.Popen] = []
        self.adopted: list[tuple[int, str]] = []

    def start(self, args: list[str], **popen_kwargs) -> subprocess.Popen:
        """``args`` in a new session, with SIGINT at its default even where pytest runs with it
        ignored (a background job of a script: then a Ctrl-C the test sends would be lost)."""
        proc = subprocess.Popen(args, start_new_session=True, preexec_fn=_interruptible, **popen_kwargs)
        self.started.append(proc)
        self.running.append(proc)
        return proc

    def end(self, proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """End ``proc`` and its group now (``end_process``); returns its exit status."""
        if proc in self.running:
            self.running.remove(proc)
        return end_process(proc, sig, timeout, group=True)

    def adopt(self, pids) -> None:
        """Processes a started one started (found by pid): SIGKILLed after the test if they are still
        there, whatever group they are in (the same pid and start time: not a newcomer with a reused pid)."""
        self.adopted += [(int(pid), t) for pid in pids if (t := _start_time(int(pid))) is not None]

    def end_all(self) -> None:
        while self.running:
            self.end(self.running[-1])  # the last started first
        for pid, started_at in self.adopted:
            if _start_time(pid) == started_at:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        for proc in self.started:
            for pipe in (proc.stdin, proc.stdout, proc.stderr):
                if pipe is not None:
                    pipe.close()


DAEMON_MODULE = "aofc_rig.operate.daemon"


def end_daemons(marker: str) -> int:
    """SIGTERM every rig daemon whose environment holds ``marker`` (NAME=VALUE: the operator
    commands of this test session started them, and they outlive a command by design), SIGKILL
    one still there after 5 s; how many there were."""
    found = []
    for entry in Path("/proc").glob("[0-9]*"):
        try:
            if (DAEMON_MODULE.encode() in (entry / "cmdline").read_bytes()
                    and marker.encode() in (entry / "environ").read_bytes().split(b"\0")):
                found.append((int(entry.name), _start_time(int(entry.name))))
        except OSError:
            continue
    for pid, _ in found:
        os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + 5.0
    for pid, started_at in found:
        while running(pid, started_at) and time.monotonic() < deadline:
            time.sleep(0.01)
        if running(pid, started_at):
            os.kill(pid, signal.SIGKILL)
    return len(found)


def assert_no_child_processes() -> None:
    """Every process the test started has ended and been reaped."""
    with pytest.raises(ChildProcessError):
        os.waitpid(-1, os.WNOHANG)


def run_process(args: list[str], timeout: float, **popen_kwargs) -> subprocess.CompletedProcess:
    """``subprocess.run(args, capture_output=True, text=True, timeout=timeout)``, except that the
    process leads a group of its own and whatever is left of the group is killed when it returns,
    times out or the test is interrupted (``subprocess.run`` kills only the process itself)."""
    with subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                          **popen_kwargs) as proc:
        try:
            out, err = proc.communicate(timeout=timeout)
        finally:
            end_process(proc, signal.SIGKILL, group=True)
    return subprocess.CompletedProcess(args, proc.returncode, out, err)


def closed_pipe_run(args, timeout=120):
    """``args`` with stdout a pipe whose reader has gone (`rig ... | head` once head has exited)."""
    read, write = os.pipe()
    os.close(read)  # before the process starts: every write it makes fails
    try:
        with subprocess.Popen(args, stdout=write, stderr=subprocess.PIPE, text=True, start_new_session=True) as proc:
            try:
                _, err = proc.communicate(timeout=timeout)
            finally:
                end_process(proc, signal.SIGKILL, group=True)
    finally:
        os.close(write)
    return proc.returncode, err


def assert_strictly_readable(bag: Path) -> dict[str, int]:
    """Every record of ``bag`` decoded by rosbags, a strict reader this project did not write (it
    refuses a CDR message whose length is not the message's), and its counts per topic those of
    `rig bag info`; returns them."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from rig_bag import reader

    counts: dict[str, int] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as strict:
        for connection, _, raw in strict.messages():
            strict.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    assert counts == {t.name: t.count for t in reader.read_info(bag).topics if t.count}
    return counts


def assert_same_as_headless(run, duration: float):
    """``run`` (a graph.GraphRun of the proposed scenario) is the headless loop's, to 1e-12."""
    import numpy as np

    from aofc_experiments import closed_loop, scenarios

    headless = closed_loop.run(scenarios.get("proposed"), duration)
    assert len(run.trajectory) == len(headless)
    worst = max(float(np.max(np.abs(run.trajectory[c] - headless[c]))) for c in closed_loop.COLUMNS)
    assert worst <= 1e-12, f"graph and headless differ by {worst}"
    return worst


class Harness:
    """One executor with the nodes under test and a peer node to publish and listen (an rclpy
    context must be up: the fixture ``harness``)."""

    def __init__(self, *nodes) -> None:
        from rclpy.node import Node

        from rig_common.runtime import make_executor

        self.peer = Node("test_peer")
        self.nodes = [*nodes, self.peer]
        self.executor = make_executor()
        for node in self.nodes:
            self.executor.add_node(node)
        self.received: dict[str, list] = {}

    def listen(self, topic) -> list:
        from rig_common import messages

        got = self.received.setdefault(topic.name, [])
        messages.subscribe(self.peer, topic, lambda ns, v: got.append((ns, v)), lambda reason: None)
        return got

    def writer(self, topic, names=None):
        """A messages.JointStateWriter of the topic's messages (``names``: of other, malformed ones)."""
        from rig_common import messages

        return messages.JointStateWriter(self.peer, topic, names)

    def until(self, condition, timeout_s: float = 10.0) -> bool:
        from rig_common.runtime import spin_until

        return spin_until(self.executor, condition, timeout_s)

    def close(self) -> None:
        for node in self.nodes:
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()


def diagnostics_listener(h: Harness) -> dict[str, list]:
    """Every status received, per status name."""
    from diagnostic_msgs.msg import DiagnosticArray

    from rig_common import topics

    by_name: dict[str, list] = {}
    h.peer.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name,
                               lambda m: [by_name.setdefault(s.name, []).append(s) for s in m.status],
                               topics.DIAGNOSTICS.qos)
    return by_name
