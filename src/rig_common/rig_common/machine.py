"""What else runs on the machine beside a realtime run, started and ended by `rig`: CPU load at
normal priority (`rig bench --load K`), and idle spinners that keep every CPU awake
(``--keep-awake``).

Why keep the CPUs awake: a CPU with nothing to run halts, and waking it costs time the loop
waits for. On this project's VMs (KVM, no cpuidle driver) an idle vCPU's halt hands it back to
the host, and the host gives it back late: while the 1-kHz loop ran, vmstat showed 45-50% of the
guest's CPU time stolen, against 2-6% with both vCPUs busy, and the bare floor chain answered
38-88% of its samples on time instead of 98.8-99.1% (docs/performance.md, "Real time"). A spinner at
SCHED_IDLE runs only when nothing else wants its CPU, so it takes nothing from the loop or from
normal work; what it costs is power, the whole time. /dev/cpu_dma_latency, the usual way to keep
CPUs out of deep idle states, changed nothing here (there are no idle states to keep them out of).
"""
from __future__ import annotations

import os
import subprocess
import sys
from contextlib import contextmanager
from typing import Iterator

from . import lifeline

BUSY = "while True: pass"
IDLE_SPIN = ("import os, sys; os.sched_setaffinity(0, {int(sys.argv[1])}); "
             "os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))\n" + BUSY)


@contextmanager
def _processes(commands: list[list[str]]) -> Iterator[None]:
    procs = [lifeline.start(command, stdin=subprocess.DEVNULL) for command in commands]
    try:
        yield
    finally:
        for p in procs:
            p.kill()
            p.wait()


def cpu_load(processes: int):
    """``processes`` CPU-bound processes at normal priority for the length of the block (the
    ordinary work of a machine the rig shares), ended on the way out."""
    return _processes([[sys.executable, "-c", BUSY] for _ in range(processes)])


def keep_awake(on: bool = True):
    """With ``on``, one SCHED_IDLE spinner on each CPU this process may use, for the length of
    the block: no CPU halts while the loop runs."""
    cpus = sorted(os.sched_getaffinity(0)) if on else []
    return _processes([[sys.executable, "-c", IDLE_SPIN, str(cpu)] for cpu in cpus])
