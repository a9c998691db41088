"""The end of a recorded process run (aofc_rig.graph.composition.stop): a recorder is given time as
long as its bag grows (on a slow machine it has more left to write when asked to stop), and one that
writes nothing is killed and its bag rebuilt, so that no run leaves a damaged bag (issue 37)."""
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from aofc_rig.graph import composition
from support import BIN, descendants, wait_for

STALL_S = 1.0
"""STOP_TIMEOUT_S in the stop() test: how long a process may do no work before it is killed."""
WORKER = """
import signal, sys, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
print("ready", flush=True)
sys.stdin.readline()  # asked to stop: write a line every 0.1 s for ROUNDS rounds, then sleep on
with open(sys.argv[1], "a") as out:
    for _ in range(int(sys.argv[2])):
        out.write("more\\n"); out.flush(); time.sleep(0.1)
time.sleep(3600 * (sys.argv[3] == "hang"))
"""
"""A process that ignores SIGINT, works on for ROUNDS rounds once told (on stdin) it was sent one, then
ends, or with "hang" never does."""


def stopped(tmp_path: Path, processes, rounds: int, then: str) -> tuple[bool, int]:
    """stop() of a WORKER, its work its file's size: whether it killed it, and its exit status."""
    out = tmp_path / f"work_{then}"
    out.touch()
    proc = processes.start([sys.executable, "-c", WORKER, str(out), str(rounds), then], stdin=subprocess.PIPE,
                           stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline() == "ready\n"  # SIGINT ignored from now on
    proc.stdin.write("stop\n")
    proc.stdin.flush()
    killed = composition.stop([proc], {proc: lambda: out.stat().st_size})
    assert out.read_text().count("more") == rounds
    return killed == [proc], proc.returncode


def test_a_process_whose_work_goes_on_is_given_time_and_one_doing_nothing_is_killed(tmp_path, processes,
                                                                                   monkeypatch):
    monkeypatch.setattr(composition, "STOP_TIMEOUT_S", STALL_S)
    assert stopped(tmp_path, processes, 30, "end") == (False, 0)  # 3 s of work: three times STALL_S
    assert stopped(tmp_path, processes, 5, "hang") == (True, -signal.SIGKILL)  # works 0.5 s, then nothing


@pytest.mark.realtime
def test_a_recorder_that_stops_writing_is_killed_and_its_bag_rebuilt(tmp_path, processes):
    """The recorder is stopped (SIGSTOP) during the run, mid-chunk perhaps, as a wedged one is:
    the run says it killed it and rebuilt its bag, which a strict reader then reads whole."""
    from support import assert_strictly_readable

    bag = tmp_path / "bag"
    rig = processes.start([str(BIN / "rig"), "sim", "--mode", "realtime", "--processes", "--layout", "1",
                           "--duration", "3", "--record", str(bag)], stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, text=True)

    pid = wait_for(lambda: next(iter(descendants(rig.pid, "recorder_node")), None), "the run's recorder process", 60.0)
    # once it has flushed a chunk or two of the running loop (it flushes every 0.5 s)
    wait_for(lambda: composition.bag_bytes(bag) > 100_000, "the recorder's first chunks", 60.0)
    os.kill(pid, signal.SIGSTOP)
    _, err = rig.communicate(timeout=120)
    assert rig.returncode == 1, err  # the bag lacks the samples after the stop: the run's record check says so
    assert "rig: warning: the recorder wrote nothing for 5 s after it was asked to stop and was killed; its bag " \
           "was rebuilt from what it had written" in err
    assert "the run's record (the recorder's bag) is incomplete" in err.strip().splitlines()[-1]
    counts = assert_strictly_readable(bag)
    assert counts["/encoders"] > 0 and not bag.with_name("bag.recovering").exists()
