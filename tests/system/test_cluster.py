"""`rig sweep --scheduler` and `rig study --scheduler`: their batches as tasks of a real Dask
cluster (a scheduler and two single-thread workers, processes started here on 127.0.0.1): the
same rows as local processes, also when a worker is killed in the middle, and one line for a
scheduler that is not there."""
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from aofc_experiments import study, sweep, tasks
from aofc_experiments.report import json_safe
from support import STUDY_SHORT_DURATIONS, Processes, run_process

DASK = str(Path(sys.executable).with_name("dask"))
RUNS, SEED, DURATION = 6, 3, 4.0
"""Two batches (one per worker and scheme) of a few seconds each: long enough to kill a worker in one."""
WAIT_S = 60.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster():
    """(address, {worker address: pid}) of a scheduler with two workers; ended after the tests."""
    procs = Processes()
    address = f"tcp://127.0.0.1:{free_port()}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    try:
        procs.start([DASK, "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1],
                     "--no-dashboard"], **quiet)
        for _ in range(2):
            procs.start([DASK, "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard"], **quiet)
        with tasks.connect(address, WAIT_S) as client:
            client.wait_for_workers(2, timeout=WAIT_S)
        yield address
    finally:
        procs.end_all()


@pytest.fixture(scope="module")
def local_rows():
    return json_safe(sweep.run(RUNS, SEED, DURATION, workers=2))


def test_the_cluster_gives_the_rows_of_local_processes(cluster, local_rows):
    assert json_safe(sweep.run(RUNS, SEED, DURATION, scheduler=cluster)) == local_rows


def test_a_study_on_the_cluster_gives_what_local_processes_give(cluster, small_study):
    """Two tasks of two readings (the default and three drawn), 9-s runs; on two local processes:
    the fixture small_study (conftest.py), the same study."""
    def run(**where):
        return json_safe(study.run(3, seed=4, durations=STUDY_SHORT_DURATIONS, per_task=2, **where))
    assert run(scheduler=cluster) == small_study


def test_a_worker_killed_mid_run_is_survived_with_the_same_rows(cluster, local_rows):
    result: dict[str, object] = {}
    run = threading.Thread(target=lambda: result.update(rows=sweep.run(RUNS, SEED, DURATION, scheduler=cluster)))
    with tasks.connect(cluster) as client:
        run.start()
        deadline = time.monotonic() + WAIT_S
        while not all(client.processing().values()) or len(client.processing()) < 2:
            assert time.monotonic() < deadline, "the workers never both ran a batch"
            time.sleep(0.05)
        victim = next(iter(client.run(os.getpid).values()))  # a worker's process, busy with a batch
        os.kill(victim, signal.SIGKILL)
        run.join(timeout=WAIT_S * 2)
        assert not run.is_alive(), "the sweep did not finish after the worker died"
        assert len(client.nthreads()) == 1  # the other worker did the dead one's batch again
    assert json_safe(result["rows"]) == local_rows


def test_an_unreachable_scheduler_is_one_line_and_exit_2(rig_exe, tmp_path):
    start = time.monotonic()
    out = run_process([rig_exe, "sweep", "--runs", "2", "--duration", "1", "--out", str(tmp_path),
                       "--scheduler", f"tcp://127.0.0.1:{free_port()}"], 60)
    elapsed = time.monotonic() - start
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "no Dask scheduler answered" in lines[0], out.stderr
    assert elapsed < 20.0, f"{elapsed:.1f} s to give up"
