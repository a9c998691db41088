"""Faults: a node process killed and restarted in a realtime run; a message lost for good in
lockstep (lost samples that are resent: tests/graph/test_lost_samples.py).

Every wait is on an event (a message, a status) with a generous deadline; nothing sleeps.
Every process started here is ended here."""
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node

from rig_bag import reader
from rig_bag.recorder_node import source_time_ns
from rig_common import messages, topics
from rig_common.diagnostics import PROCESS_KEY
from rig_common.runtime import make_executor, spin_until
from support import end_process, run_process

BIN = Path(sys.executable).parent

AMPLIFIER = "actuator_node: amplifier"

RATES = slice(topics.GROUND_TRUTH.index("omega1"), topics.GROUND_TRUTH.index("omega3") + 1)


class Processes:
    """The node processes of one test, by name, each with its log; ended by the fixture."""

    def __init__(self, logs: Path) -> None:
        self.logs, self.procs = logs, {}

    def start(self, name: str, *params: str) -> subprocess.Popen:
        args = [str(BIN / name), "--ros-args", "-p", "mode:=realtime", *[a for p in params for a in ("-p", p)]]
        with open(self.logs / f"{name}.log", "a") as log:
            self.procs[name] = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)
        return self.procs[name]

    def stop(self, name: str, sig=signal.SIGINT) -> int:
        """``sig``, then SIGKILL if the process has not exited within 10 s; returns its exit status."""
        return end_process(self.procs.pop(name), sig, timeout=10)

    def stop_all(self) -> None:
        for name in list(self.procs):
            self.stop(name)

    def logs_text(self) -> str:
        """The nodes' logs, to explain a failure."""
        return "\n".join(f"--- {log.name}\n{log.read_text()[-2000:]}" for log in sorted(self.logs.glob("*.log")))


@pytest.fixture
def processes(tmp_path):
    """(In this module, in place of conftest's: the node processes by name, with their logs.)"""
    procs = Processes(tmp_path)
    yield procs
    procs.stop_all()


class Listener(Node):
    """Commands, applied voltages, internals, ground truth and the amplifier's statuses."""

    def __init__(self) -> None:
        super().__init__("fault_listener")
        self.got = {}
        for topic in (topics.COMMAND, topics.APPLIED, topics.INTERNALS_TOPIC, topics.GROUND_TRUTH_TOPIC):
            store = self.got.setdefault(topic.name, [])
            messages.subscribe(self, topic, lambda ns, v, store=store: store.append((ns, v)), lambda reason: None)
        self.statuses: dict[str, list] = {}
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name,
                                 lambda m: [self.statuses.setdefault(s.name, []).append(s) for s in m.status],
                                 topics.DIAGNOSTICS.qos)

    @property
    def amplifier(self) -> list:
        return self.statuses.get(AMPLIFIER, [])

    def stale(self, name: str) -> bool:
        return any(s.level == DiagnosticStatus.ERROR and "stale input" in s.message
                   for s in self.statuses.get(name, []))


def watchdog(status) -> str:
    return {v.key: v.value for v in status.values}["watchdog"]


def process(status) -> str:
    return {v.key: v.value for v in status.values}[PROCESS_KEY]


@pytest.mark.realtime
def test_controller_then_plant_killed_mid_run_and_restarted(ros, processes, tmp_path):
    listener = Listener()
    executor = make_executor()
    executor.add_node(listener)
    got = listener.got
    bag = tmp_path / "bag"

    def heard_twice(name: str) -> bool:
        """Two statuses of the process that sent the latest one under ``name``."""
        processes = [process(s) for s in listener.statuses.get(name, [])]
        return processes.count(processes[-1]) >= 2 if processes else False
    try:
        processes.start("recorder_node", f"bag:={bag}")
        for name in ("actuator_node", "reference_node", "aofc_node"):
            processes.start(name)
        processes.start("pendulum_node", "start_subscribers:=2")  # the controller and this listener
        # every stream matched to this listener (endpoints match one by one, and volatile
        # readers miss what was sent before they matched)
        assert spin_until(executor, lambda: all(len(v) > 500 for v in got.values()), 60.0), "the loop did not start"

        # two statuses of the controller heard first, so that the recorder has one from before the kill
        # and the bag can tell the restart (seen: killed before its first 1-Hz status, no restart in the bag)
        assert spin_until(executor, lambda: heard_twice("aofc_node: controller"), 30.0)
        processes.stop("aofc_node", signal.SIGKILL)
        # once it has ended (realtime stamps are system time): a sample stamped later cannot have been
        # answered by it (taken before the kill, a loaded machine let it answer a few more, seen)
        killed_ns = time.time_ns()
        killed_at = len(got[topics.APPLIED.name])
        assert spin_until(executor, lambda: any(s.level == DiagnosticStatus.ERROR and "watchdog" in s.message
                                                for s in listener.amplifier), 30.0), \
            (f"{len(listener.amplifier)} amplifier statuses, the last: "
             f"{[(s.level, s.message) for s in listener.amplifier[-3:]]}; applied after the kill: "
             f"{sum(ns > killed_ns for ns, _ in got[topics.APPLIED.name])}\n{processes.logs_text()}")
        assert spin_until(executor, lambda: got[topics.APPLIED.name][-1][0] > killed_ns, 5.0)

        def at_rest() -> bool:  # no controller: the plant coasts, and the friction (34) stops it
            truth = got[topics.GROUND_TRUTH_TOPIC.name][-1][1]
            return all(abs(w) < 1e-3 for w in truth[RATES])
        assert spin_until(executor, at_rest, 30.0), f"still moving: {got[topics.GROUND_TRUTH_TOPIC.name][-1][1][RATES]}"
        # after the kill only the tripped watchdog speaks: 0 V (the dead zone can also give an exact
        # 0 V before it, so the check is by stamp, not by the first 0 V seen)
        assert all(v == (0.0,) for ns, v in got[topics.APPLIED.name] if ns > killed_ns)

        commands_before, applied_before = len(got[topics.COMMAND.name]), len(got[topics.APPLIED.name])
        processes.start("aofc_node")  # a new process: its initial state (what it sends before this
        # listener has matched it is lost to the listener, so its very first u_nn = 0 is not observable here)
        assert spin_until(executor, lambda: len(got[topics.COMMAND.name]) > commands_before + 500, 60.0), \
            processes.logs_text()
        assert spin_until(executor, lambda: watchdog(listener.amplifier[-1]) == "ok", 30.0)

        def resumed() -> bool:  # a voltage other than the tripped watchdog's 0 V, after the restart (a
            # loaded listener may still be working through the 0-V messages queued while it was tripped)
            return any(v != (0.0,) for _, v in got[topics.APPLIED.name][applied_before:])
        assert spin_until(executor, resumed, 30.0), f"control did not resume\n{processes.logs_text()}"
        assert killed_at > 0

        processes.stop("pendulum_node", signal.SIGKILL)  # now the plant: its readers see stale input
        listener.statuses.clear()
        assert spin_until(executor, lambda: listener.stale("aofc_node: controller")
                          and listener.stale("actuator_node: amplifier"), 30.0)
        assert processes.procs["aofc_node"].poll() is None and processes.procs["actuator_node"].poll() is None
        commands_before = len(got[topics.COMMAND.name])
        processes.start("pendulum_node", "start_subscribers:=2")
        assert spin_until(executor, lambda: len(got[topics.COMMAND.name]) > commands_before + 500, 60.0)
        # the new plant's statuses (1 Hz of wall time) name its process: two heard here, so that the
        # recorder has the first before it stops (seen: stopped before any, no restart in the bag)
        assert spin_until(executor, lambda: heard_twice("pendulum_node: plant"), 30.0)

        heard = list(got[topics.APPLIED.name])
        assert processes.stop("recorder_node") == 0
        info = reader.read_info(bag)
        recorded = {t.name: t.count for t in info.topics}
        # it kept recording through the kill and the restart: what this listener heard from the bag's first
        # on (the recorder may match the amplifier later than the listener: seen 293 of 3,509 before it)
        first_ns = next(source_time_ns(m.data) for _, _, m in reader.iter_messages(info, topics=["/motor/applied"]))
        assert recorded["/motor/applied"] >= 0.99 * sum(ns >= first_ns for ns, _ in heard)
        # `rig bag info` says which nodes restarted: the controller once, the plant once
        from rig_bag import baginfo

        assert {node: len(times) for node, times in baginfo.as_dict(info)["restarts"].items()} == {
            "aofc_node": 1, "pendulum_node": 1}
    finally:
        executor.remove_node(listener)
        listener.destroy_node()
        executor.shutdown()


def test_a_message_lost_for_good_in_lockstep_ends_the_run_with_a_clear_error(rig_exe):
    out = run_process([rig_exe, "sim", "--mode", "lockstep", "--duration", "1", "--fault-topic", "encoders",
                       "--drop", "1", "--fault-after", "300"], timeout=120)
    assert out.returncode == 1
    error = [line for line in out.stderr.splitlines() if line.startswith("rig: error:")]
    assert len(error) == 1 and "no applied voltage answered sample 300" in error[0], out.stderr
