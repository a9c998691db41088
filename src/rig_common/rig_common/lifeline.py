"""Processes that end with the process that started them, by any death of it, SIGKILL included:
the kernel sends the child SIGTERM when its parent dies (prctl PR_SET_PDEATHSIG, set in the child
between fork and exec), and a child whose parent died before that ends at once. A node takes
SIGTERM as Ctrl-C: it stops, says its summary, and a recorder closes its bag.

The signal follows the *thread* that started the child: start children from a thread that lives
as long as they should (`rig` starts them from its main thread)."""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess

PR_SET_PDEATHSIG = 1
"""From <linux/prctl.h>."""
_prctl = ctypes.CDLL(None, use_errno=True).prctl  # resolved here, not in the forked child


def start(args: list[str], **popen_kwargs) -> subprocess.Popen:
    """``subprocess.Popen(args, **popen_kwargs)``, the child ending with this process."""
    parent = os.getpid()

    def end_with_parent() -> None:
        _prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != parent:  # died between fork and prctl: no signal will come
            os._exit(128 + signal.SIGTERM)

    return subprocess.Popen(args, preexec_fn=end_with_parent, **popen_kwargs)
