"""A parameter set during a realtime run of the default layout (the four loop nodes in one
rig_container at SCHED_FIFO 50, every thread pinned to one CPU): it takes effect at a sample the
bag names, and the run ends on time. On 65fa87d the set froze that process for good
(docs/performance.md, "Thread pools"). The container's parameter host (rig_common.parameter_host)
judges the set and builds its redesign, and ends with the run."""
import json
import re
import subprocess
import sys
from pathlib import Path

from aofc_rig.graph import record
from rig_bag import reader
from support import descendants, run_process, running, wait_for

BIN = Path(sys.executable).parent
DURATION_S = 10
END_MARGIN_S = 60.0
"""[s] After its duration, how long the run may take to start and finish: its node processes' start
and the recorder's drain, on a slow machine; a frozen run never ends."""


def rig(*args: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess:
    return run_process([str(BIN / "rig"), *args], timeout_s)


def test_a_set_in_the_default_realtime_layout_takes_effect_and_the_run_ends_on_time(processes, tmp_path):
    bag = tmp_path / "bag"
    sim = processes.start([str(BIN / "rig"), "sim", "--mode", "realtime", "--processes", "--duration",
                           str(DURATION_S), "--json", "--record", str(bag)],
                          stdout=subprocess.PIPE, stderr=(tmp_path / "sim.log").open("w"), text=True)
    # the loop closed: the container spins, scheduled and pinned
    assert rig("topic", "echo", "/motor/command", "--once", "--timeout", str(END_MARGIN_S),
               timeout_s=END_MARGIN_S + 10).returncode == 0
    done = rig("param", "set", "/aofc_node", "gamma_m", "0.75", "--timeout", "20")
    assert done.returncode == 0 and done.stdout.strip() == "Set parameter successful", done
    assert rig("param", "get", "/aofc_node", "gamma_m").stdout.strip() == "Double value is: 0.75"
    # the container's parameter host judged the set and built its redesign
    hosts = descendants(sim.pid, "rig_common.parameter_host")
    assert len(hosts) == 1 and not descendants(sim.pid, "rig_common.redesign"), hosts
    try:
        out, _ = sim.communicate(timeout=DURATION_S + END_MARGIN_S)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"the run did not end within {DURATION_S + END_MARGIN_S} s: "
                             f"{(tmp_path / 'sim.log').read_text()[-2000:]}") from None
    assert sim.returncode == 0, (tmp_path / "sim.log").read_text()[-2000:]
    wait_for(lambda: not any(running(pid, started) for pid, started in hosts.items()),
             "the parameter host to end with its process", END_MARGIN_S)
    assert json.loads(out)["realtime_samples"] == DURATION_S * 1000
    changes = {kv.value for array in statuses(bag) for status in array.status if status.name.startswith("aofc_node")
               for kv in status.values if kv.key == "last_parameter_change"}
    assert len(changes) == 1, changes
    change = changes.pop()
    # taken at a sample's start, or between two callbacks by the node's hand-over timer
    assert re.fullmatch(r"gamma_m: 0\.5 -> 0\.75 \((from|after) the sample stamped [0-9.]+ s\)", change), change
    stamp_ns = round(float(change.rsplit("stamped ", 1)[1].removesuffix(" s)")) * 1e9)
    sampled = sorted(record.from_bag(bag).rows["encoders"])
    assert sampled[0] < stamp_ns < sampled[-1]  # a sample of the run's, not one before or after it


def statuses(bag: Path) -> list:
    """The /diagnostics arrays of a bag."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    return [deserialize_message(message.data, DiagnosticArray)
            for _, _, message in reader.iter_messages(reader.read_info(bag), topics=["/diagnostics"])]
