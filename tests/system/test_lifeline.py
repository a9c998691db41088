"""Nothing outlives `rig`: the processes of its run (the loop's, the recorder's, the Foxglove
bridge's) end when it dies, SIGKILL included (rig_common.lifeline)."""
import os
import signal
import subprocess
from pathlib import Path

import pytest

from support import BIN, wait_for

END_S = 2.0
"""How soon after `rig`'s death its processes must be gone (issue 23)."""


def _children(pid: int) -> dict[int, str]:
    """The processes whose parent is ``pid``, each with its start time (so that a reused pid is
    not taken for it)."""
    found = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # gone meanwhile
            continue
        if int(fields[1]) == pid:
            found[int(stat.parent.name)] = fields[19]
    return found


def _alive(pid: int, started: str) -> bool:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return False
    return fields[19] == started and fields[0] != "Z"


@pytest.mark.realtime
def test_no_process_of_a_run_outlives_a_killed_rig(processes):
    rig = processes.start([str(BIN / "rig"), "sim", "--mode", "realtime", "--processes", "--duration", "60",
                           "--live", "0"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    children: dict[int, str] = {}

    def started() -> bool:
        children.update(_children(rig.pid))
        return len(children) >= 3  # the loop's process, the recorder's and the bridge's
    wait_for(started, "rig's three processes", 60.0)
    os.kill(rig.pid, signal.SIGKILL)
    rig.wait(timeout=10)
    wait_for(lambda: not any(_alive(pid, t) for pid, t in children.items()),
             f"every process of the run gone within {END_S:g} s of rig's SIGKILL", END_S)
