"""CPU time and peak memory of running processes, from Linux /proc (for a graph run's processes and `rig bench`)."""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

TICKS = os.sysconf("SC_CLK_TCK")


@dataclass(frozen=True)
class Usage:
    cpu_s: float
    """User plus system CPU time so far [s]."""
    rss_peak_mb: float
    """Peak resident set size (VmHWM) [MB]."""
    rss_mb: float
    """Resident set size now (VmRSS) [MB]."""


def usage(pid: int) -> Usage | None:
    """The process's usage now; None if it is gone (or exited and not yet reaped)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        status = Path(f"/proc/{pid}/status").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    fields = stat.rsplit(")", 1)[1].split()  # after "pid (comm)": state is fields[0]
    cpu = (int(fields[11]) + int(fields[12])) / TICKS  # utime, stime (fields 14 and 15 of proc(5))
    kb = {line.split(":")[0]: int(line.split()[1]) for line in status.splitlines()
          if line.startswith(("VmHWM:", "VmRSS:"))}
    if "VmHWM" not in kb:  # a zombie (exited, not yet reaped) has no memory left to report: gone
        return None
    return Usage(cpu, kb["VmHWM"] / 1024.0, kb["VmRSS"] / 1024.0)


@dataclass
class Monitor:
    """Samples named processes now and then; keeps, per name, every (time, usage) seen, so that
    a process that exits on its own is still reported up to its last sample."""

    pids: dict[str, int]
    interval_s: float = 0.5
    history: dict[str, list[tuple[float, Usage]]] = field(default_factory=dict)
    _next: float = 0.0

    def sample(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now < self._next:
            return
        self._next = now + self.interval_s
        for name, pid in self.pids.items():
            u = usage(pid)
            if u is not None:
                self.history.setdefault(name, []).append((now, u))

    def report(self) -> dict[str, dict[str, float]]:
        """Per process: ``cpu_pct`` (of one core, between its first and latest samples) and
        ``rss_mb`` (peak)."""
        result = {}
        for name, series in self.history.items():
            (t0, u0), (t1, u1) = series[0], series[-1]
            span = t1 - t0
            result[name] = {"cpu_pct": 100.0 * (u1.cpu_s - u0.cpu_s) / span if span > 0 else float("nan"),
                            "rss_mb": u1.rss_peak_mb}
        return result
