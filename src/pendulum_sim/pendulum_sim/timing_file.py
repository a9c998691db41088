"""The realtime plant's record of its loop (rig_common.health.AnswerTimes, ``timing_file``) written
to disk as the run goes, by a thread of its own: held in the process, the record grew it by 43 MB
an hour (12 bytes a sample), which made the hour's soak judge the loop's process as growing.
The entries settle a second after their sample (an answer can still come until then), go to two
raw files beside the record, and become its .npz (LoopRecord.load) once the run is over."""
from __future__ import annotations

import queue
import threading
from array import array
from pathlib import Path

import numpy as np

from rig_common.runtime import keep_off_the_loop

THREAD_NAME = "timing file"


class TimingFile:
    """:meth:`put` is AnswerTimes' sink (a few microseconds of the loop's thread: the writing is
    this object's thread's); :meth:`close` writes the .npz at ``path`` from what was put."""

    def __init__(self, path: str) -> None:
        self.path = Path(path)
        self._parts = tuple(self.path.with_name(f"{self.path.name}.{kind}") for kind in ("stamps", "latency"))
        self._files = tuple(open(part, "wb") for part in self._parts)
        self._queue: queue.SimpleQueue[tuple[bytes, bytes] | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._write, name=THREAD_NAME, daemon=True)
        self._thread.start()

    def put(self, stamps: array, latency_us: array) -> None:
        self._queue.put((stamps.tobytes(), latency_us.tobytes()))

    def _write(self) -> None:
        keep_off_the_loop()
        while (entries := self._queue.get()) is not None:
            for file, data in zip(self._files, entries, strict=True):
                file.write(data)

    def close(self) -> None:
        """Everything put so far written, then the record as one .npz; the raw files removed."""
        self._queue.put(None)
        self._thread.join()
        for file in self._files:
            file.close()
        stamps, latency = (np.fromfile(part, dtype=kind) for part, kind in zip(self._parts, (np.int64, np.float32),
                                                                               strict=True))
        with open(self.path, "wb") as out:
            np.savez(out, stamp_ns=stamps, latency_us=latency)
        for part in self._parts:
            part.unlink()
