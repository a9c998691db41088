"""Nothing outlives `rig`: the processes of its run (the loop's, the recorder's, the Foxglove
bridge's) end when it dies, SIGKILL included (rig_common.lifeline), and so does the run's
temporary folder (aofc_rig.graph.composition.run_folder)."""
import os
import signal
import subprocess
import tempfile
from pathlib import Path

import pytest

from aofc_rig.graph.composition import FOLDER_PREFIX
from support import BIN, children, running, wait_for

END_S = 2.0
"""How soon after `rig`'s death its processes and its folder must be gone (issue 23)."""


@pytest.mark.realtime
def test_nothing_of_a_run_outlives_a_killed_rig(processes):
    rig = processes.start([str(BIN / "rig"), "sim", "--mode", "realtime", "--processes", "--duration", "60",
                           "--live", "0"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    seen: dict[int, str] = {}

    def folders() -> list[Path]:
        """This rig's run folders (others' runs may be under way beside it)."""
        return list(Path(tempfile.gettempdir()).glob(f"{FOLDER_PREFIX}{rig.pid}_*"))

    def started() -> bool:
        seen.update(children(rig.pid))
        return len(seen) >= 4 and len(folders()) == 1  # the loop's, the recorder's, the bridge's, the folder's reaper
    wait_for(started, "rig's four processes and its run folder", 60.0)
    os.kill(rig.pid, signal.SIGKILL)
    rig.wait(timeout=10)
    wait_for(lambda: not any(running(pid, t) for pid, t in seen.items()) and not folders(),
             f"every process of the run and its folder gone within {END_S:g} s of rig's SIGKILL", END_S)
