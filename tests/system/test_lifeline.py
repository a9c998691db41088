"""Nothing outlives `rig`: the processes of its run (the loop's, the recorder's, the Foxglove
bridge's) end when it dies, SIGKILL included (rig_common.lifeline)."""
import os
import signal
import subprocess

import pytest

from support import BIN, children, running, wait_for

END_S = 2.0
"""How soon after `rig`'s death its processes must be gone (issue 23)."""


@pytest.mark.realtime
def test_no_process_of_a_run_outlives_a_killed_rig(processes):
    rig = processes.start([str(BIN / "rig"), "sim", "--mode", "realtime", "--processes", "--duration", "60",
                           "--live", "0"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    seen: dict[int, str] = {}

    def started() -> bool:
        seen.update(children(rig.pid))
        return len(seen) >= 3  # the loop's process, the recorder's and the bridge's
    wait_for(started, "rig's three processes", 60.0)
    os.kill(rig.pid, signal.SIGKILL)
    rig.wait(timeout=10)
    wait_for(lambda: not any(running(pid, t) for pid, t in seen.items()),
             f"every process of the run gone within {END_S:g} s of rig's SIGKILL", END_S)
