"""Composing the node graph without launch: the nodes in this process and executor, or each node
executable as a process of its own; the observers (probe, recorder) always run here."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import numpy as np
import rclpy
import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter

from rig_common import messages, topics
from rig_common.params_file import PARAMETERS_KEY, RIG_NODES
from rig_common.runtime import freeze_start_up_objects, make_executor, spin_until

from . import procstats
from .plan import GraphError, GraphPlan
from .probe import OBSERVED, ProbeNode

DOWNSTREAM = tuple(t.name for t in OBSERVED if t.publisher != "pendulum_node")
"""The observed topics published by the nodes other than the plant."""
STARTUP_TIMEOUT_S = 30.0
"""Wall time for the graph to answer its first sample (processes starting, discovery)."""
DRAIN_TIMEOUT_S = 5.0
"""Wall time for the last messages to reach the observers once the plant has stopped."""
PROGRESS_PERIOD_S = 0.25
"""Wall time between progress reports of a one-process run. Only runs that ask for progress
split the executor's spin into such slices: one unbroken spin_until_future_complete is the
path with the long record (this rclpy's EventsExecutor has known stalls, FACTS.md)."""
SLOWEST = 0.1
"""A run slower than this fraction of real time (after start-up) is reported as failed."""
STOP_TIMEOUT_S = 5.0
"""Wall time a node process has to stop on SIGINT before it is killed."""


@dataclass
class Observers:
    """The executor of this process, with the probe and, when recording, the recorder in it."""

    executor: object
    probe: ProbeNode
    recorders: list[Node] = field(default_factory=list)

    def complete(self, steps: int) -> bool:
        """Every observer has the run's ``steps`` messages on every observed topic (lockstep)."""
        names = ["/" + t.name for t in OBSERVED]
        return self.probe.complete(steps) and all(node.recorded()[name] >= steps
                                                  for node in self.recorders for name in names)


@dataclass
class Finished:
    """How a run ended: the sampling's wall time (ProbeNode.sampling_wall_s), the samples the
    plant published (None: count them at the probe), per-topic publisher counts (one-process
    runs), the process monitor (process runs), and the plant's record of its loop (realtime)."""

    wall_s: float
    samples: int | None = None
    published: dict[str, int] = field(default_factory=dict)
    monitor: procstats.Monitor | None = None
    answer_latency_us: np.ndarray | None = None
    """Realtime: the plant's record, each sample's answer latency [µs] (-1: unanswered)."""


@contextmanager
def observers(plan: GraphPlan) -> Iterator[Observers]:
    """The observers of a run; the bag is finished and every observer destroyed on the way out."""
    observed = Observers(make_executor(), ProbeNode())
    if plan.record is not None and "recorder_node" not in plan.parameters:
        from rig_bag.recorder_node import RecorderNode

        observed.recorders.append(RecorderNode(parameter_overrides=[
            Parameter("bag", value=str(plan.record)), Parameter("use_sim_time", value=plan.lockstep)]))
    nodes = [observed.probe, *observed.recorders]
    for node in nodes:
        observed.executor.add_node(node)
    try:
        yield observed
    finally:
        for node in nodes:
            observed.executor.remove_node(node)
            node.destroy_node()  # the recorder's finishes the bag
        observed.executor.shutdown()


def _budget(plan: GraphPlan) -> float:
    return STARTUP_TIMEOUT_S + plan.steps * plan.dt / SLOWEST


def _wait(plan: GraphPlan, observed: Observers, plant_done: Callable[[], bool],
          plant_error: Callable[[], str | None], progress: Callable[[], None] = lambda: None) -> float:
    """Spin until the plant has published its samples and the observers have the answers;
    returns the wall time of the sampling (ProbeNode.sampling_wall_s). ``progress`` is called on
    every turn."""
    budget = _budget(plan)
    executor = observed.executor
    if not spin_until(executor, lambda: progress() or plant_done() or plant_error() is not None, budget):
        raise GraphError(f"the graph did not finish {plan.steps} samples within {budget:.0f} s")
    if plant_error() is not None:
        raise GraphError(plant_error())
    if plan.lockstep and not spin_until(executor, lambda: observed.complete(plan.steps), DRAIN_TIMEOUT_S):
        raise GraphError(f"the run's last messages did not all arrive within {DRAIN_TIMEOUT_S:.0f} s "
                         f"(of {plan.steps} per topic)")
    if not plan.lockstep:
        spin_until(executor, lambda: False, 0.2)  # let the answers to the last samples arrive
    return observed.probe.sampling_wall_s()


def run_in_process(plan: GraphPlan, observed: Observers) -> Finished:
    """The nodes in this process, in the observers' executor."""
    from aofc_controller.aofc_node import AofcNode
    from pendulum_sim.actuator_node import ActuatorNode
    from pendulum_sim.fault_node import FaultNode
    from pendulum_sim.pendulum_node import PendulumNode
    from reference_gen.reference_node import ReferenceNode

    classes = {"reference_node": ReferenceNode, "fault_node": FaultNode, "aofc_node": AofcNode,
               "actuator_node": ActuatorNode, "pendulum_node": PendulumNode}
    executor = observed.executor
    nodes: list[Node] = []
    with tempfile.TemporaryDirectory(prefix="rig_graph_") as tmp:
        timing = _ask_timing(plan, Path(tmp))
        try:
            for name in RIG_NODES:
                if name in plan.parameters:
                    overrides = [Parameter(k, value=v) for k, v in plan.parameters[name].items()]
                    nodes.append(classes[name](parameter_overrides=overrides,
                                               cli_args=["--ros-args", *plan.remap_args(name)]))
            for node in nodes:
                node.announce_start()
                executor.add_node(node)
            freeze_start_up_objects()
            plant = nodes[-1]
            if plan.progress is None:
                executor.spin_until_future_complete(plant.done, _budget(plan))  # no Python loop per message
            else:  # the same, PROGRESS_PERIOD_S at a time
                deadline = time.monotonic() + _budget(plan)
                while not plant.done.done() and rclpy.ok() and time.monotonic() < deadline:
                    executor.spin_until_future_complete(plant.done, PROGRESS_PERIOD_S)
                    plan.progress(plant.counts["samples"])
            for node in nodes[:-1]:  # the run is over for every node: summaries, no watchdog trip
                node.finish()
            wall = _wait(plan, observed, plant.finished, lambda: plant.error)
            published = {w.topic: w.count for node in nodes for w in vars(node).values()
                         if isinstance(w, messages.JointStateWriter)}
            finished = Finished(wall, plant.counts["samples"], published)
        finally:
            for node in nodes:
                executor.remove_node(node)
                node.destroy_node()  # the plant's writes its timing record
        finished.answer_latency_us = _load(timing)
        return finished


def run_processes(plan: GraphPlan, observed: Observers) -> Finished:
    """Each node executable as a process, from parameter files of the plan."""
    bindir = Path(sys.executable).parent
    procs: dict[str, subprocess.Popen] = {}
    with tempfile.TemporaryDirectory(prefix="rig_graph_") as tmp:
        logs = {name: Path(tmp) / f"{name}.log" for name in RIG_NODES}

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
            path.write_text(yaml.safe_dump({name: {PARAMETERS_KEY: plan.parameters[name]}}))
            with open(logs[name], "w") as log:
                return subprocess.Popen([str(bindir / name), "--ros-args", "--params-file", str(path),
                                         *plan.remap_args(name)],
                                        stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)

        timing = _ask_timing(plan, Path(tmp))
        try:
            for name in RIG_NODES[:-1]:
                if name in plan.parameters:
                    procs[name] = launch(name)
            downstream = [t for t in DOWNSTREAM if t != topics.REFERENCE.name or "reference_node" in plan.parameters]
            if not spin_until(observed.executor, lambda: observed.probe.connected(downstream) or failure() is not None,
                              STARTUP_TIMEOUT_S) or failure() is not None:
                raise GraphError(failure() or f"the nodes did not come up within {STARTUP_TIMEOUT_S:.0f} s")
            freeze_start_up_objects()
            plant = procs["pendulum_node"] = launch("pendulum_node")  # the plant last, once the probe hears the others
            monitor = procstats.Monitor({"rig": os.getpid(), **{name: p.pid for name, p in procs.items()}})
            samples = observed.probe.counter(topics.ENCODERS.name)

            def report() -> None:
                monitor.sample()
                if plan.progress is not None:
                    plan.progress(samples())
            wall = _wait(plan, observed, lambda: plant.poll() == 0, failure, report)
            monitor.sample(force=True)
            return Finished(wall, monitor=monitor, answer_latency_us=_load(timing))
        finally:
            stop(procs.values())


def _ask_timing(plan: GraphPlan, folder: Path) -> Path | None:
    """Realtime: have the plant keep its record of the loop and write it into ``folder``."""
    if plan.lockstep:
        return None
    timing = folder / "plant_timing.npy"
    plan.parameters["pendulum_node"]["timing_file"] = str(timing)
    return timing


def _load(timing: Path | None) -> np.ndarray | None:
    """The plant's record of its loop, written as it ended."""
    try:
        return None if timing is None else np.load(timing)
    except (OSError, ValueError) as error:
        raise GraphError(f"the plant's timing record {timing.name} could not be read: {error}") from None


def stop(procs) -> None:
    """SIGINT every process still running, then SIGKILL what has not stopped in STOP_TIMEOUT_S."""
    procs = list(procs)
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    deadline = time.monotonic() + STOP_TIMEOUT_S
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
