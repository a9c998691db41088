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


POLL_S = 0.2
"""[s] How often a local map's bar reads the steps its processes have done."""
_done = None
"""In a local pool's process: the pool's shared count of steps done (:func:`advance`)."""


def advance(steps: int) -> None:
    """A task has done ``steps`` more steps (closed_loop.run_batch's ``advance``): counted into the
    bar of the local map that runs it; nothing elsewhere (on a cluster the bar counts tasks)."""
    if _done is not None:
        with _done.get_lock():
            _done.value += steps


def _start_process(done) -> None:
    global _done
    _done = done
    _default_signals()


class Local:
    """``slots`` local processes (fork: they inherit the imported modules, no ROS here, and start
    in milliseconds)."""

    def __init__(self, slots: int) -> None:
        self.slots, self.description = slots, f"{slots} local processes"

    def map(self, fn: Callable[[J], R], jobs: Sequence[J], desc: str, steps: int | None = None,
            progress: Callable[[int], None] | None = None) -> list[R]:
        """``fn`` of every job, in job order. With ``steps``, the jobs' steps in all (each
        counting its own with :func:`advance`), the bar counts steps, read every POLL_S, and
        ``progress(steps done)`` is called as often; else it counts jobs done."""
        context = multiprocessing.get_context("fork")
        done = context.Value("q", 0)
        with context.Pool(min(self.slots, len(jobs)), _start_process, (done,)) as pool:
            if steps is None:
                return list(tqdm(pool.imap(fn, jobs), total=len(jobs), desc=desc, unit="batch", disable=None))
            result = pool.map_async(fn, jobs)
            with tqdm(total=steps, desc=desc, unit="step", unit_scale=True, disable=None) as bar:
                while True:
                    result.wait(POLL_S)
                    bar.update(done.value - bar.n)
                    if progress is not None:
                        progress(done.value)
                    if result.ready():
                        return result.get()


class Cluster:
    """The workers of a Dask scheduler; ``slots``: their threads, together."""

    def __init__(self, client, address: str) -> None:
        self.client = client
        self.slots = max(1, sum(client.nthreads().values()))
        self.description = f"the Dask cluster at {address} ({len(client.nthreads())} workers, {self.slots} threads)"

    def map(self, fn: Callable[[J], R], jobs: Sequence[J], desc: str, steps: int | None = None,
            progress: Callable[[int], None] | None = None) -> list[R]:
        """``fn`` of every job, in job order; the bar counts tasks done (``steps`` and
        ``progress``, for a local map's bar, are not reported from a cluster's workers)."""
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
