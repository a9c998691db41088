"""The platform's floor, measured by `rig bench` beside the loop (README, "Speed"): the loop's
transport and scheduling with no computation. Three processes pass one sample around,
plant → controller → amplifier → plant, each publishing what it received on the next hop
with the loop's message layouts, QoS, executor and scheduling:

- chain: the source samples on a 1-kHz timer and records when each answer comes back, as the
  realtime plant does (rig_common.health.AnswerTimes); readers keep the newest sample only;
- ring: the source sends the next sample as soon as the answer to the last arrives, as the
  lockstep plant does; readers keep every sample. Its figure is steps per second.

Each process is ``python -m aofc_rig.floor ROLE MODE ...``; :func:`measure` starts the three and
ends them.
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

from rig_common import messages, topics
from rig_common.health import AnswerTimes
from rig_common.runtime import freeze_start_up_objects, make_executor, publish_synchronously, use_realtime_priority

HOPS = (topics.ENCODERS, topics.COMMAND, topics.APPLIED)
"""The loop's hops in order; the floor's topics carry their layouts, under ``floor/``."""
ROLES = {"source": (2, 0), "controller": (0, 1), "amplifier": (1, 2)}
"""Each process's (input hop, output hop)."""
MODES = ("chain", "ring")
PING = 0
"""The stamp the source sends until an answer shows the ring is up (sample stamps: wall time,
or the ring's 1, 2, ...)."""
PING_PERIOD_S = 0.1
SETTLE_S = 0.2
"""Chain: wall time after the last sample for the last answers to come back."""
TIMEOUT_S = 120.0
"""Wall time for one floor measurement, start-up included."""


def _hop(index: int) -> topics.Topic:
    hop = HOPS[index]
    return dataclasses.replace(hop, name=f"floor/{hop.name}")


class FloorNode(Node):
    """One process of the floor. A relay publishes each sample it receives on its next hop; the
    source sends ``steps`` samples (chain: one per 1-kHz tick; ring: one per answer) and
    completes ``done`` when it has their answers."""

    def __init__(self, role: str, mode: str, steps: int = 0) -> None:
        super().__init__(f"floor_{role}")
        self.chain, self.steps = mode == "chain", steps
        self.done = Future()
        self.answer_times = AnswerTimes(keep=True)
        """Chain: each sample's answer latency, as the plant records it."""
        self.answers = 0
        self.wall_s = 0.0
        """Ring: wall time from the first sample to the last answer."""
        first, second = ROLES[role]
        self._out = messages.JointStateWriter(self, _hop(second))
        values = (0.0,) * len(HOPS[second].names)
        self._values = values
        if role == "source":
            callback = self._on_answer
            self.create_timer(0.001, self._on_tick)
        else:
            publish = self._out.publish

            def callback(ns: int, _: tuple) -> None:
                publish(ns, values)
        self._in = messages.subscribe(self, _hop(first), callback, self._malformed,
                                      topics.NEWEST_QOS if self.chain else topics.SAMPLE_QOS)
        self._started = 0
        """Monotonic time [ns] the ping's answer came back (0: not yet)."""
        self._last = 0
        """Monotonic time [ns] the latest ping or chain sample went out."""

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
            return {"latency_us": np.asarray(self.answer_times.latency_us).tolist()}
        return {"steps": self.answers, "wall_s": self.wall_s}


def main(args: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m aofc_rig.floor", description=__doc__.split("\n\n")[0])
    parser.add_argument("role", choices=tuple(ROLES))
    parser.add_argument("mode", choices=MODES)
    parser.add_argument("--steps", type=int, default=1000, help="source: samples to send")
    parser.add_argument("--rt-priority", type=int, default=0, help="SCHED_FIFO priority (0: normal scheduling)")
    parser.add_argument("--out", type=Path, help="source: write the figures here (JSON)")
    options = parser.parse_args(args)
    publish_synchronously()
    rclpy.init(args=[])
    try:
        node = FloorNode(options.role, options.mode, options.steps)
        executor = make_executor()
        executor.add_node(node)
        if options.rt_priority:
            use_realtime_priority(options.rt_priority, node.get_name())
        freeze_start_up_objects()
        while rclpy.ok() and not node.done.done():
            executor.spin_until_future_complete(node.done, timeout_sec=0.1)
        error = node.done.result() if node.done.done() else None
        if options.out is not None and node.done.done() and error is None:
            options.out.write_text(json.dumps(node.result()))
        executor.remove_node(node)
        node.destroy_node()
        if error:
            print(f"{node.get_name()}: error: {error}", file=sys.stderr)
            return 1
        return 0
    except KeyboardInterrupt:
        return 0
    finally:
        rclpy.try_shutdown()


def measure(mode: str, steps: int, rt_priority: int = 0) -> dict[str, object]:
    """One floor measurement: the three processes, ``steps`` samples; the source's figures."""
    from .composition import stop

    with tempfile.TemporaryDirectory(prefix="rig_floor_") as tmp:
        out = Path(tmp) / "floor.json"

        def launch(role: str) -> subprocess.Popen:
            return subprocess.Popen([sys.executable, "-m", "aofc_rig.floor", role, mode, "--steps", str(steps),
                                     "--rt-priority", str(rt_priority), "--out", str(out)],
                                    stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        procs = [launch(role) for role in ("amplifier", "controller", "source")]
        try:
            code = procs[-1].wait(timeout=TIMEOUT_S)
            if code != 0 or not out.exists():
                raise RuntimeError(f"the floor's source exited with status {code}: "
                                   f"{procs[-1].stderr.read().decode().strip()[-300:]}")
            return json.loads(out.read_text())
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"the floor ({mode}) did not finish {steps} samples within {TIMEOUT_S:.0f} s") from None
        finally:
            stop(procs)
            for p in procs:
                p.stderr.close()


if __name__ == "__main__":
    sys.exit(main())
