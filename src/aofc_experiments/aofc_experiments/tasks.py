"""Where the batches of a sweep run: on local processes, or as tasks of a Dask distributed
cluster (``--scheduler ADDRESS``). Either way the same function runs on the same batches (a
pure function of its job), so the results are the same; results come back in job order.

On a cluster, Dask reruns the task of a worker that dies on another worker (up to its
``distributed.scheduler.allowed-failures``, 3 by default); the rerun gives the same rows.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
from contextlib import contextmanager
from typing import Callable, Iterator, Sequence, TypeVar

from tqdm import tqdm

J = TypeVar("J")
R = TypeVar("R")
CONNECT_TIMEOUT_S = 5.0
"""How long a scheduler has to answer before `--scheduler` gives up (one line, exit 2)."""


class SchedulerUnreachable(ValueError):
    """No Dask scheduler answered at the address given."""


def _default_signals() -> None:
    """In a pool's process: SIGTERM ends it (the pool's end sends it; `rig` turns it into
    KeyboardInterrupt, which would print a traceback per process), and Ctrl-C is the parent's."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class Local:
    """``slots`` local processes (fork: they inherit the imported modules, no ROS here, and start
    in milliseconds)."""

    def __init__(self, slots: int) -> None:
        self.slots, self.description = slots, f"{slots} local processes"

    def map(self, fn: Callable[[J], R], jobs: Sequence[J], desc: str) -> list[R]:
        with multiprocessing.get_context("fork").Pool(min(self.slots, len(jobs)), _default_signals) as pool:
            return list(tqdm(pool.imap(fn, jobs), total=len(jobs), desc=desc, unit="batch", disable=None))


class Cluster:
    """The workers of a Dask scheduler; ``slots``: their threads, together."""

    def __init__(self, client, address: str) -> None:
        self.client = client
        self.slots = max(1, sum(client.nthreads().values()))
        self.description = f"the Dask cluster at {address} ({len(client.nthreads())} workers, {self.slots} threads)"

    def map(self, fn: Callable[[J], R], jobs: Sequence[J], desc: str) -> list[R]:
        from distributed import as_completed

        futures = self.client.map(fn, list(jobs), pure=False)
        for _ in tqdm(as_completed(futures, loop=self.client.loop), total=len(futures), desc=desc, unit="batch",
                      disable=None):
            pass
        return self.client.gather(futures)


def connect(scheduler: str, timeout_s: float = CONNECT_TIMEOUT_S):
    """A distributed.Client of the scheduler at ``scheduler``; SchedulerUnreachable if none
    answers within ``timeout_s``."""
    from distributed import Client

    try:
        return Client(scheduler, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as error:
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise SchedulerUnreachable(f"--scheduler {scheduler}: no Dask scheduler answered within "
                                   f"{timeout_s:g} s ({reason})") from None


@contextmanager
def runner(scheduler: str | None = None, workers: int | None = None) -> Iterator[Local | Cluster]:
    """The cluster at ``scheduler`` if given, else ``workers`` local processes (default: one per core)."""
    if scheduler is None:
        yield Local(workers or os.cpu_count() or 1)
        return
    with connect(scheduler) as client:
        yield Cluster(client, scheduler)
