"""The platform's floor, measured by `rig bench` beside the loop (docs/performance.md, "Speed"): the loop's
transport and scheduling with no computation. Bare nodes pass one sample around,
plant → controller → amplifier → plant, each publishing what it received on the next hop with
the loop's message layouts, QoS, executor and scheduling:

- chain: the source samples on a 1-kHz timer and records when each answer comes back, as the
  realtime plant does (rig_common.health.AnswerTimes); readers keep the newest sample only; a
  reference node publishes at 1 kHz to the controller, as the loop's does. The nodes are grouped
  into processes as the loop's layout groups the rig's nodes (aofc_rig.graph.layouts.LAYOUTS), so that a
  layout is read against a floor of its own shape;
- ring: the source sends the next sample as soon as the answer to the last arrives, as the
  lockstep plant does; readers keep every sample; three processes. Its figure is steps per second.

Each process is ``python -m aofc_rig.bench.floor ROLE[,ROLE...] MODE ...``; :func:`measure` starts them
and ends them.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.task import Future

from aofc_rig.graph.layouts import DEFAULT_LAYOUT, LAYOUTS
from rig_common import handoff, lifeline, messages, runtime, topics
from rig_common.health import AnswerTimes
from rig_common.node import SchedulingOptions

HOPS = (topics.ENCODERS, topics.COMMAND, topics.APPLIED, topics.REFERENCE)
"""The loop's hops in order, and the reference; the floor's topics carry their layouts, under
``floor/``."""
ROLES = {"source": (2, 0), "controller": (0, 1), "amplifier": (1, 2), "reference": (None, 3)}
"""Each node's (input hop, output hop)."""
OF_NODE = {"pendulum_node": "source", "aofc_node": "controller", "actuator_node": "amplifier",
           "reference_node": "reference"}
"""Which of the rig's nodes each role stands for."""
MODES = ("chain", "ring")
PING = 0
"""The stamp the source sends until an answer shows the ring is up (sample stamps: wall time,
or the ring's 1, 2, ...)."""
PERIOD_S = 0.001
"""The loop's period, as the plant samples."""
PING_PERIOD_S = 0.1
SETTLE_S = 0.2
"""Chain: wall time after the last sample for the last answers to come back."""
START_TIMEOUT_S = 60.0
"""Wall time for a floor measurement's processes to start and find each other, besides the
2 ms a step it may take (the chain takes 1)."""


def _hop(index: int) -> topics.Topic:
    hop = HOPS[index]
    return dataclasses.replace(hop, name=f"floor/{hop.name}")


class FloorNode(handoff.ScopedTimers, Node):
    """One node of the floor. A relay publishes each sample it receives on its next hop (the
    controller also reads the reference, as the loop's does); the reference publishes on a 1-kHz
    timer (chain only); the source sends ``steps`` samples (chain: one per 1-kHz tick; ring: one
    per answer) and completes ``done`` when it has their answers."""

    def __init__(self, role: str, mode: str, steps: int = 0) -> None:
        super().__init__(f"floor_{role}")
        self.chain, self.steps = mode == "chain", steps
        self.done = Future()
        self.answer_times = AnswerTimes(round(PERIOD_S * 1e9), keep=True)
        """Chain: each sample's answer latency, as the plant records it."""
        self.answers = 0
        self.wall_s = 0.0
        """Ring: wall time from the first sample to the last answer."""
        first, second = ROLES[role]
        self._out = messages.JointStateWriter(self, _hop(second))
        values = (0.0,) * len(HOPS[second].names)
        self._values = values
        qos = topics.NEWEST_QOS if self.chain else topics.SAMPLE_QOS
        self._started = 0
        """Monotonic time [ns] the ping's answer came back (0: not yet)."""
        self._last = 0
        """Monotonic time [ns] the latest ping or chain sample went out."""
        if role == "reference":
            if self.chain:
                self.create_timer(PERIOD_S, lambda: self._out.publish(self.get_clock().now().nanoseconds, values))
            return
        if role == "source":
            callback = self._on_answer
            self.create_timer(PERIOD_S, self._on_tick)
        else:
            publish = self._out.publish

            def callback(ns: int, _: tuple) -> None:
                publish(ns, values)
        if role == "controller" and self.chain:
            messages.subscribe(self, _hop(3), lambda ns, y_d: None, self._malformed, qos)
        self._in = messages.subscribe(self, _hop(first), callback, self._malformed, qos)

    def _malformed(self, reason: str) -> None:
        if not self.done.done():
            self.done.set_result(f"malformed message on {reason}")

    def _on_tick(self) -> None:
        now = time.monotonic_ns()
        if not self._started:  # ping until the whole ring is up: a sample sent before it is lost
            if self._out.subscribers() >= 1 and now - self._last > PING_PERIOD_S * 1e9:
                self._out.publish(PING, self._values)
                self._last = now
            return
        if not self.chain:
            return
        if self.answer_times.samples < self.steps:
            ns = self.get_clock().now().nanoseconds
            self._out.publish(ns, self._values)
            self.answer_times.sample(ns, now)
            self._last = now
        elif now - self._last > SETTLE_S * 1e9 and not self.done.done():
            self.done.set_result(None)

    def _on_answer(self, ns: int, _: tuple) -> None:
        now = time.monotonic_ns()
        if not self._started:
            if ns == PING:
                self._started = now
                if not self.chain:
                    self._out.publish(PING + 1, self._values)
            return
        if self.chain:
            self.answer_times.answer(ns, now)
            return
        if ns != self.answers + 1:
            return  # a late answer to a ping
        self.answers += 1
        if self.answers < self.steps:
            self._out.publish(self.answers + 1, self._values)
        elif not self.done.done():
            self.wall_s = (now - self._started) / 1e9
            self.done.set_result(None)

    def result(self) -> dict[str, object]:
        if self.chain:
            return {"stamp_ns": np.asarray(self.answer_times.stamps).tolist(),
                    "latency_us": np.asarray(self.answer_times.latency_us).tolist()}
        return {"steps": self.answers, "wall_s": self.wall_s}


def _roles(text: str) -> list[str]:
    roles = text.split(",")
    unknown = [r for r in roles if r not in ROLES]
    if unknown or len(set(roles)) != len(roles):
        raise argparse.ArgumentTypeError(f"invalid choice: {text!r} (roles: {', '.join(ROLES)}, comma-separated)")
    return roles


def main(args: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m aofc_rig.bench.floor", description=__doc__.split("\n\n")[0])
    parser.add_argument("roles", type=_roles, help=f"one or more of {', '.join(ROLES)}, comma-separated")
    parser.add_argument("mode", choices=MODES)
    parser.add_argument("--steps", type=int, default=1000, help="source: samples to send")
    parser.add_argument("--scheduling", type=json.loads, default={},
                        help="the process's scheduling, rig_common.node.SchedulingOptions as JSON")
    parser.add_argument("--out", type=Path, help="source: write the figures here (JSON)")
    options = parser.parse_args(args)
    scheduling = SchedulingOptions(**options.scheduling)
    runtime.configure_dds()
    rclpy.init(args=[])
    nodes = []
    try:
        nodes = [FloorNode(role, options.mode, options.steps) for role in options.roles]
        executor = runtime.make_executor()
        for node in nodes:
            executor.add_node(node)
        runtime.schedule_process(nodes[0].get_name(), scheduling.rt_priority, scheduling.writer_priority,
                                 runtime.cpu_set(scheduling.cpus), scheduling.lock_memory)
        if scheduling.gc_freeze:
            runtime.freeze_start_up_objects()
        source = next((node for node in nodes if node.get_name() == "floor_source"), None)
        done = source.done if source is not None else Future()  # a relay runs until stopped
        while rclpy.ok() and not done.done():
            executor.spin_until_future_complete(done, timeout_sec=0.1)
        error = done.result() if done.done() else None
        if options.out is not None and source is not None and done.done() and error is None:
            options.out.write_text(json.dumps(source.result()))
        for node in nodes:
            executor.remove_node(node)
        if error:
            print(f"{source.get_name()}: error: {error}", file=sys.stderr)
            return 1
        return 0
    except KeyboardInterrupt:
        return 0
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


def shape(mode: str, layout: int) -> list[list[str]]:
    """The floor's processes, each a list of roles, the source's last: in a chain, the rig's
    nodes' as ``layout`` groups them; in a ring, three processes."""
    if mode == "ring":
        return [["amplifier"], ["controller"], ["source"]]
    groups = [[OF_NODE[name] for name in group] for group in LAYOUTS[layout]]
    return sorted(groups, key=lambda roles: "source" in roles)


def measure(mode: str, steps: int, scheduling: SchedulingOptions | None = None,
            layout: int = DEFAULT_LAYOUT) -> dict[str, object]:
    """One floor measurement: its processes (:func:`shape`), ``steps`` samples; the source's figures."""
    from aofc_rig.graph.composition import stop

    options = json.dumps(dataclasses.asdict(scheduling or SchedulingOptions()))
    with tempfile.TemporaryDirectory(prefix="rig_floor_") as tmp:
        out = Path(tmp) / "floor.json"

        def launch(roles: list[str]) -> subprocess.Popen:
            return lifeline.start([sys.executable, "-m", "aofc_rig.bench.floor", ",".join(roles), mode, "--steps",
                                   str(steps), "--scheduling", options, "--out", str(out)],
                                  stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        procs = [launch(roles) for roles in shape(mode, layout)]
        timeout = START_TIMEOUT_S + 0.002 * steps
        try:
            code = procs[-1].wait(timeout=timeout)
            if code != 0 or not out.exists():
                raise RuntimeError(f"the floor's source exited with status {code}: "
                                   f"{procs[-1].stderr.read().decode().strip()[-300:]}")
            return json.loads(out.read_text())
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"the floor ({mode}) did not finish {steps} samples within {timeout:.0f} s") from None
        finally:
            stop(procs)
            for p in procs:
                p.stderr.close()


if __name__ == "__main__":
    sys.exit(main())
