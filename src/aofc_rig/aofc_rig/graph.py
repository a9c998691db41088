"""The node graph without launch: the four nodes in one executor, or as four processes.

A probe node subscribes to every loop topic and rebuilds the run as a :class:`Trajectory`,
so that the graph reports the same metrics as the headless loop.
"""
from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import rclpy
import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from pendulum_sim.link import LinkParams
from rig_common import messages, topics
from rig_common.cdr import JointStateLayout
from rig_common.runtime import make_executor, spin_until

from . import procstats
from .closed_loop import COLUMNS, Trajectory, steps_for
from .scenarios import Scenario

NODES = ("pendulum_node", "actuator_node", "aofc_node", "reference_node", "fault_node")
"""The executables; fault_node only runs when a Fault is asked for."""
FAULT_READERS = {topics.ENCODERS.name: "aofc_node", topics.REFERENCE.name: "aofc_node",
                 topics.COMMAND.name: "actuator_node", topics.APPLIED.name: "pendulum_node"}
"""The loop's links a Fault can be put on, and the node reading each (the probe and the
recorder keep reading the topic itself)."""
DOWNSTREAM = (topics.REFERENCE.name, topics.COMMAND.name, topics.APPLIED.name, topics.INTERNALS_TOPIC.name)
"""The probe's topics published by the nodes other than the plant."""
STARTUP_TIMEOUT_S = 30.0
"""Wall time for the graph to answer its first sample (processes starting, discovery)."""
DRAIN_TIMEOUT_S = 5.0
"""Wall time for the last messages to reach the probe once the plant has stopped."""
PROGRESS_PERIOD_S = 0.25
"""Wall time between progress reports of a one-process run. Only runs that ask for progress
split the executor's spin into such slices: one unbroken spin_until_future_complete is the
path with the long record (this rclpy's EventsExecutor has known stalls, FACTS.md)."""
SLOWEST = 0.1
"""A run slower than this fraction of real time (after start-up) is reported as failed."""


@dataclass(frozen=True)
class Fault:
    """A faulty link (pendulum_sim.fault_node) on ``topic``, in front of the node that reads it."""

    topic: str
    link: LinkParams

    def __post_init__(self) -> None:
        if self.topic not in FAULT_READERS:
            raise ValueError(f"a fault can be put on one of {', '.join(FAULT_READERS)}, not {self.topic!r}")

    def remaps(self) -> dict[str, list[str]]:
        """Per node, its remapping arguments: the reader reads ``faulty/<topic>`` instead."""
        faulty = f"faulty/{self.topic}"
        return {FAULT_READERS[self.topic]: [f"{self.topic}:={faulty}"],
                "fault_node": [f"in:={self.topic}", f"out:={faulty}"]}


def _remap_args(remaps: dict[str, list[str]], name: str) -> list[str]:
    return [arg for remap in remaps.get(name, []) for arg in ("-r", remap)]


class GraphError(RuntimeError):
    """The graph did not run to the end (a node failed, a message never came)."""


def _fields(obj, prefix: str = "") -> dict[str, object]:
    return {prefix + f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}


def node_parameters(scenario: Scenario, mode: str, steps: int) -> dict[str, dict[str, object]]:
    """The ROS parameters that make the four nodes run ``scenario``."""
    if scenario.nominal:
        raise ValueError("the nominal scenario has no rig to run a graph on: use --headless")
    lockstep = mode == "lockstep"
    common = {"mode": mode, "use_sim_time": lockstep}
    c = scenario.controller
    truth = {"truth.model_gain": c.model_gain, "truth.model_pole": c.model_pole, "truth.u_lim_hat": c.u_lim_hat}
    return {
        "pendulum_node": {**common, **_fields(scenario.plant), **_fields(scenario.encoder, "encoder."), **truth,
                          "max_steps": steps},
        "actuator_node": {**common, **_fields(scenario.actuator)},
        "aofc_node": {**common, **_fields(scenario.controller)},
        "reference_node": {**common, **_fields(scenario.reference)},
    }


@dataclass
class Probe:
    """Per-topic records keyed by stamp [ns], their first arrival (system time [ns]), and
    message counts."""

    rows: dict[str, dict[int, tuple[float, ...]]] = field(default_factory=dict)
    arrivals: dict[str, dict[int, int]] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)

    def latencies(self) -> tuple[np.ndarray, np.ndarray]:
        """(stamps, latencies): for each answered sample in stamp order, the arrival of its applied
        voltage minus its stamp [ns] (meaningful in realtime, where stamps are wall time)."""
        applied, samples = self.arrivals[topics.APPLIED.name], self.rows[topics.ENCODERS.name]
        pairs = sorted((ns, arrival - ns) for ns, arrival in applied.items() if ns in samples)
        return np.array([ns for ns, _ in pairs], dtype=np.int64), np.array([lat for _, lat in pairs])


class ProbeNode(Node):
    SUBSCRIBED = ((topics.ENCODERS, "position", topics.DISKS), (topics.REFERENCE, "position", topics.DISKS[2:]),
                  (topics.COMMAND, "effort", topics.MOTOR), (topics.APPLIED, "effort", topics.MOTOR),
                  (topics.INTERNALS_TOPIC, "position", topics.INTERNALS),
                  (topics.GROUND_TRUTH_TOPIC, "position", topics.GROUND_TRUTH))

    def __init__(self) -> None:
        super().__init__("rig_probe")
        self._raw: dict[str, list[tuple[bytes, int]]] = {}
        """Per topic: (message, system time [ns] of its arrival)."""
        self._subs = {}
        for topic, _, _ in self.SUBSCRIBED:
            self._raw[topic.name] = []
            self._subs[topic.name] = self.create_subscription(topic.msg_type, topic.name,
                                                              self._arrival(self._raw[topic.name]),
                                                              topics.RECORDER_QOS, raw=True)

    @staticmethod
    def _arrival(store: list):
        append, now = store.append, time.time_ns
        return lambda raw: append((raw, now()))

    def connected(self, topic_names) -> bool:
        """Every listed subscription has met its publisher."""
        return all(self._subs[name].get_publisher_count() >= 1 for name in topic_names)

    def counts(self) -> dict[str, int]:
        return {name: len(raw) for name, raw in self._raw.items()}

    def counter(self, topic_name: str) -> Callable[[], int]:
        """A cheap function giving the messages received so far on that topic."""
        return self._raw[topic_name].__len__

    def complete(self, steps: int) -> bool:
        """Every loop topic has ``steps`` messages (lockstep: the whole run has arrived)."""
        return all(len(raw) >= steps for raw in self._raw.values())

    def decode(self) -> Probe:
        """The records, decoded once the run is over (raw delivery keeps the loop fast)."""
        data = Probe(counts=self.counts())
        for topic, attr, names in self.SUBSCRIBED:
            rows = data.rows[topic.name] = {}
            arrivals = data.arrivals[topic.name] = {}
            read = JointStateLayout(names, attr).read
            for raw, arrival in self._raw[topic.name]:
                message = read(raw)
                if message is not None:
                    rows[message[0]] = message[1]
                    arrivals.setdefault(message[0], arrival)
        return data


def trajectory(scenario: Scenario, probe: Probe, lockstep: bool) -> Trajectory:
    """Rows for the samples that were answered, in stamp order (the headless COLUMNS)."""
    rows = probe.rows
    samples = sorted(rows[topics.ENCODERS.name])
    references = rows[topics.REFERENCE.name]
    ref_stamps = np.array(sorted(references))
    table = []
    for ns in samples:
        try:
            y = rows[topics.ENCODERS.name][ns][2]
            u = rows[topics.COMMAND.name][ns][0]
            g = rows[topics.APPLIED.name][ns][0]
            u_lc, u_dc, u_nn, y_m, _, e_hat1, e_hat2 = rows[topics.INTERNALS_TOPIC.name][ns]
            truth = rows[topics.GROUND_TRUTH_TOPIC.name][ns]
        except KeyError:
            continue  # realtime: a sample the loop did not answer
        if lockstep:
            y_d = references[ns][0]
        else:  # the latest reference the controller can have seen
            i = np.searchsorted(ref_stamps, ns, side="right") - 1
            y_d = references[int(ref_stamps[max(i, 0)])][0] if len(ref_stamps) else 0.0
        t = (ns - samples[0]) / messages.NS_PER_S
        table.append((t, y_d, y, y_m, u, g, u_lc, u_dc, u_nn, e_hat1, e_hat2, truth[0], *truth[1:4]))
    data = dict(zip(COLUMNS, np.array(table, dtype=float).reshape(len(table), len(COLUMNS)).T))
    return Trajectory(scenario, data)


@dataclass
class GraphRun:
    trajectory: Trajectory
    counts: dict[str, int]
    """Messages received by the probe, per topic (a resent lockstep sample counts twice)."""
    latency_ns: np.ndarray
    """Realtime: arrival at the probe of each applied voltage minus the stamp of the sample it
    answers (sample → controller → amplifier → probe) [ns], in stamp order; empty in lockstep."""
    wall_s: float
    samples: int
    """Samples the plant published (lockstep: exactly the requested steps)."""
    published: dict[str, int] = field(default_factory=dict)
    """Messages each loop topic's publisher sent (one-process runs only)."""
    latency_stamps_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """The stamps of the samples ``latency_ns`` is for."""
    received: dict[str, np.ndarray] = field(default_factory=dict)
    """Per topic, the sorted distinct stamps the probe received [ns]."""
    usage: dict[str, dict[str, float]] = field(default_factory=dict)
    """Four-process runs: per node process, and for this process (probe and any recorder) as
    "rig", ``cpu_pct`` of one core and peak ``rss_mb`` (procstats.Monitor)."""
    rss_mb: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    """Four-process runs: per process, (monotonic time [s], resident set size [MB]) every 0.5 s."""

    @property
    def stamps(self) -> dict[str, int]:
        """Distinct stamps received by the probe, per topic."""
        return {name: len(received) for name, received in self.received.items()}


def run(scenario: Scenario, mode: str, duration: float | None = None, processes: bool = False,
        record: Path | None = None, with_reference: bool = True,
        progress: Callable[[int], None] | None = None, fault: Fault | None = None) -> GraphRun:
    """Run the scenario through the node graph, recording every topic into the bag directory
    ``record`` if given. ``with_reference=False`` leaves the reference to someone else (a bag
    being played, say). ``progress`` is called now and then with the samples done so far.
    ``fault`` puts a faulty link on one of the loop's topics. Raises GraphError if the run
    cannot complete."""
    steps = steps_for(scenario.duration if duration is None else duration, scenario.controller.dt)
    parameters = node_parameters(scenario, mode, steps)
    readers = 2 + (record is not None)  # the controller, the probe and the recorder hear the first sample
    parameters["pendulum_node"]["start_subscribers"] = parameters["reference_node"]["start_subscribers"] = readers
    if not with_reference:
        del parameters["reference_node"]
    remaps: dict[str, list[str]] = {}
    if fault is not None:
        parameters["fault_node"] = _fields(fault.link)
        remaps = fault.remaps()
    owns_context = not rclpy.ok()
    if owns_context:  # Ctrl-C stays a KeyboardInterrupt, so that every node and process is cleaned up
        rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    try:
        with _observers(record, mode) as observed:
            run_graph = _run_processes if processes else _run_in_process
            return run_graph(scenario, mode, steps, parameters, remaps, *observed, progress)
    finally:
        if owns_context:
            rclpy.try_shutdown()


def _budget(steps: int, dt: float) -> float:
    return STARTUP_TIMEOUT_S + steps * dt / SLOWEST


def _wait(executor, complete, plant_done, plant_error, steps: int, mode: str, budget: float,
          start: float, progress: Callable[[], None] = lambda: None) -> float:
    """Spin until the plant has published ``steps`` samples and the observers have the answers
    (``complete``); returns the wall time from ``start`` to the plant's last sample.
    ``progress`` is called on every turn of the loop."""
    lockstep = mode == "lockstep"
    if not spin_until(executor, lambda: progress() or plant_done() or plant_error() is not None, budget):
        raise GraphError(f"the graph did not finish {steps} samples within {budget:.0f} s")
    if plant_error() is not None:
        raise GraphError(plant_error())
    wall = time.monotonic() - start
    if lockstep and not spin_until(executor, lambda: complete(steps), DRAIN_TIMEOUT_S):
        raise GraphError(f"the run's last messages did not all arrive within {DRAIN_TIMEOUT_S:.0f} s "
                         f"(of {steps} per topic)")
    if not lockstep:
        spin_until(executor, lambda: False, 0.2)  # let the answers to the last samples arrive
    return wall


@contextmanager
def _observers(record: Path | None, mode: str):
    """An executor with the probe (and, to record, a recorder) in it, and the test that both
    have the whole lockstep run; the bag is finished and every observer destroyed on the way out."""
    executor, probe = make_executor(), ProbeNode()
    observers: list[Node] = [probe]
    if record is not None:
        from rig_bag.recorder_node import RecorderNode

        observers.append(RecorderNode(parameter_overrides=[
            Parameter("bag", value=str(record)), Parameter("use_sim_time", value=mode == "lockstep")]))
    for node in observers:
        executor.add_node(node)
    loop_topics = ["/" + topic.name for topic, _, _ in ProbeNode.SUBSCRIBED]

    def complete(steps: int) -> bool:
        """Every observer has the run's ``steps`` messages on every loop topic (lockstep)."""
        return probe.complete(steps) and all(
            node.counts()[name] >= steps for node in observers[1:] for name in loop_topics)
    try:
        yield executor, probe, complete
    finally:
        for node in observers:
            executor.remove_node(node)
            node.destroy_node()  # the recorder's finishes the bag
        executor.shutdown()


def _result(scenario: Scenario, mode: str, probe: ProbeNode, wall: float, samples: int | None = None,
            published: dict[str, int] | None = None, monitor: procstats.Monitor | None = None) -> GraphRun:
    data = probe.decode()
    stamps, latencies = data.latencies() if mode == "realtime" else (np.zeros(0, dtype=np.int64), np.zeros(0))
    run = GraphRun(trajectory(scenario, data, mode == "lockstep"), data.counts, latencies, wall,
                   len(data.rows[topics.ENCODERS.name]) if samples is None else samples, published or {},
                   latency_stamps_ns=stamps, received={name: np.array(sorted(rows)) for name, rows in data.rows.items()})
    if monitor is not None:
        run.usage = monitor.report()
        run.rss_mb = {name: [(t, u.rss_mb) for t, u in series] for name, series in monitor.history.items()}
    return run


def _run_in_process(scenario: Scenario, mode: str, steps: int, parameters, remaps, executor, probe,
                    complete, progress: Callable[[int], None] | None) -> GraphRun:
    from aofc_controller.aofc_node import AofcNode
    from pendulum_sim.actuator_node import ActuatorNode
    from pendulum_sim.fault_node import FaultNode
    from pendulum_sim.pendulum_node import PendulumNode
    from reference_gen.reference_node import ReferenceNode

    def overrides(name: str) -> list[Parameter]:
        return [Parameter(k, value=v) for k, v in parameters[name].items()]

    nodes: list[Node] = []
    try:
        # everything downstream first, the plant (which sends sample 0) last
        for cls, name in ((ReferenceNode, "reference_node"), (FaultNode, "fault_node"), (AofcNode, "aofc_node"),
                          (ActuatorNode, "actuator_node"), (PendulumNode, "pendulum_node")):
            if name in parameters:
                nodes.append(cls(parameter_overrides=overrides(name),
                                 cli_args=["--ros-args", *_remap_args(remaps, name)]))
        for node in nodes:
            executor.add_node(node)
        plant = nodes[-1]
        start, budget = time.monotonic(), _budget(steps, scenario.controller.dt)
        if progress is None:
            executor.spin_until_future_complete(plant.done, budget)  # no Python loop per message
        else:  # the same, PROGRESS_PERIOD_S at a time
            deadline = start + budget
            while not plant.done.done() and rclpy.ok() and time.monotonic() < deadline:
                executor.spin_until_future_complete(plant.done, PROGRESS_PERIOD_S)
                progress(plant.counts["samples"])
        wall = _wait(executor, complete, plant.finished, lambda: plant.error, steps, mode, budget, start)
        published = {w.topic: w.count for node in nodes for w in vars(node).values()
                     if isinstance(w, messages.JointStateWriter)}
        return _result(scenario, mode, probe, wall, plant.counts["samples"], published)
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()


def _run_processes(scenario: Scenario, mode: str, steps: int, parameters, remaps, executor, probe,
                   complete, progress: Callable[[int], None] | None) -> GraphRun:
    bindir = Path(sys.executable).parent
    procs: dict[str, subprocess.Popen] = {}
    with tempfile.TemporaryDirectory(prefix="rig_graph_") as tmp:
        logs = {name: Path(tmp) / f"{name}.log" for name in NODES}

        def failure() -> str | None:
            """The first node that stopped when it should not have, with its last log line."""
            for name, p in procs.items():
                code = p.poll()
                if code not in (None, 0) or (code == 0 and name != "pendulum_node"):
                    lines = logs[name].read_text().strip().splitlines()
                    return f"{name} exited with status {code}: {lines[-1] if lines else 'no message'}"
            return None

        def launch(name: str) -> subprocess.Popen:
            path = Path(tmp) / f"{name}.yaml"
            path.write_text(yaml.safe_dump({name: {"ros__parameters": parameters[name]}}))
            with open(logs[name], "w") as log:
                return subprocess.Popen([str(bindir / name), "--ros-args", "--params-file", str(path),
                                         *_remap_args(remaps, name)],
                                        stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)

        try:
            for name in NODES[1:]:
                if name in parameters:
                    procs[name] = launch(name)
            downstream = [t for t in DOWNSTREAM if t != topics.REFERENCE.name or "reference_node" in parameters]
            # the plant last, once the probe hears the others
            if not spin_until(executor, lambda: probe.connected(downstream) or failure() is not None,
                              STARTUP_TIMEOUT_S) or failure() is not None:
                raise GraphError(failure() or f"the nodes did not come up within {STARTUP_TIMEOUT_S:.0f} s")
            plant = procs["pendulum_node"] = launch("pendulum_node")
            monitor = procstats.Monitor({"rig": os.getpid(), **{name: p.pid for name, p in procs.items()}})
            samples = probe.counter(topics.ENCODERS.name)

            def report() -> None:
                monitor.sample()
                if progress is not None:
                    progress(samples())
            wall = _wait(executor, complete, lambda: plant.poll() == 0, failure, steps, mode,
                         _budget(steps, scenario.controller.dt), time.monotonic(), report)
            monitor.sample(force=True)
            return _result(scenario, mode, probe, wall, monitor=monitor)
        finally:
            _stop(procs)


def _stop(procs: dict[str, subprocess.Popen]) -> None:
    """SIGINT every process still running, then SIGKILL what has not stopped within 5 s."""
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    deadline = time.monotonic() + 5.0
    for p in procs.values():
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
