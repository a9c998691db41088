import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# DDS isolation for the whole session, before anything imports rclpy: a domain of our own
# (from the process id, so that parallel sessions differ) and discovery on this host only.
os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 200)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
os.environ.pop("RIG_EXECUTOR", None)


@pytest.fixture
def ros():
    """An rclpy context for one test; shut down afterwards (the test destroys its nodes)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from rig_common.runtime import publish_synchronously

    publish_synchronously()
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    yield
    rclpy.try_shutdown()


@pytest.fixture(scope="session")
def rig_exe() -> str:
    """The `rig` entry point installed next to this interpreter (.venv/bin/rig)."""
    exe = Path(sys.executable).with_name("rig")
    found = str(exe) if exe.exists() else shutil.which("rig")
    assert found, "the rig entry point is not installed; run `make test`"
    return found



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


def _start_time(pid: int) -> str | None:
    """When process ``pid`` started (field 22 of /proc/<pid>/stat), None if there is no such process."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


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


@pytest.fixture
def processes():
    """``processes.start(args, **popen_kwargs)`` starts a process that is ended after the test."""
    procs = Processes()
    yield procs
    procs.end_all()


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
