"""A diagnostic lever, off unless asked for: with RIG_TRACEMALLOC_DIR set, a node process (or
rig_container) traces its Python allocations (tracemalloc) and writes a snapshot there every
RIG_TRACEMALLOC_EVERY_S seconds of wall time and once as it ends, so that what grows over a long
run can be named (`python -m rig_common.memtrace DIR` compares the first and the last). Tracing
slows every allocation: a run traced is not a run to take timing figures from."""
from __future__ import annotations

import itertools
import os
import sys
import threading
import time
import tracemalloc
from pathlib import Path

DIR_ENV = "RIG_TRACEMALLOC_DIR"
EVERY_ENV = "RIG_TRACEMALLOC_EVERY_S"
EVERY_S = 60.0
"""Default wall time between two snapshots: a minute, so that an hour's run leaves 60."""
FRAMES = 8
"""Frames of the stack kept per allocation: enough to tell rclpy's from ours."""


def start(name: str) -> None:
    """With RIG_TRACEMALLOC_DIR set: trace, and snapshot into it every RIG_TRACEMALLOC_EVERY_S from a
    daemon thread (files ``NAME-PID-N.snap``, N counting from 0)."""
    folder = os.environ.get(DIR_ENV)
    if not folder:
        return
    every = float(os.environ.get(EVERY_ENV, EVERY_S))
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    tracemalloc.start(FRAMES)
    taken = itertools.count()

    def snapshot() -> None:
        tracemalloc.take_snapshot().dump(str(out / f"{name}-{os.getpid()}-{next(taken):04d}.snap"))

    def keep_taking() -> None:
        while True:
            time.sleep(every)
            snapshot()

    threading.Thread(target=keep_taking, name="memtrace", daemon=True).start()
    _last.append(snapshot)


_last: list = []
"""The snapshot function of a traced process, for :func:`finish`."""


def finish() -> None:
    """A traced process's last snapshot, as it ends."""
    for snapshot in _last:
        snapshot()


def compare(folder: Path, top: int = 15) -> str:
    """Per traced process in ``folder``, the allocation sites that grew most from its first snapshot
    to its last."""
    lines = []
    by_process: dict[str, list[Path]] = {}
    for path in sorted(folder.glob("*.snap")):
        by_process.setdefault(path.name.rsplit("-", 1)[0], []).append(path)
    for process, paths in by_process.items():
        first, last = (tracemalloc.Snapshot.load(str(p)) for p in (paths[0], paths[-1]))
        total = [sum(s.size for s in snap.statistics("filename")) / 1e6 for snap in (first, last)]
        lines.append(f"{process}: {paths[0].stem} -> {paths[-1].stem}: traced {total[0]:.1f} -> {total[1]:.1f} MB")
        for stat in last.compare_to(first, "traceback")[:top]:
            frames = " < ".join(f"{Path(f.filename).name}:{f.lineno}" for f in stat.traceback[:4])
            lines.append(f"  {stat.size_diff / 1e6:+8.2f} MB {stat.count_diff:+9d} blocks  {frames}")
    return "\n".join(lines)


if __name__ == "__main__":
    print(compare(Path(sys.argv[1])))
