"""fault_node: a faulty link for fault injection. It relays sensor_msgs/JointState from `in`
to `out`, as serialized, losing, delaying and jittering messages (pendulum_sim.link).

Put it between two nodes by remapping, e.g. between the encoders and the controller:
    fault_node --ros-args -r in:=encoders -r out:=faulty/encoders -p drop:=0.05
    aofc_node --ros-args -r encoders:=faulty/encoders
Its /diagnostics status counts what it relayed, lost and holds.
"""
from __future__ import annotations

import time

from rclpy.node import Node
from sensor_msgs.msg import JointState

from rig_common import topics
from rig_common.diagnostics import Diagnostics
from rig_common.health import OK
from rig_common.parameters import DataclassParameters, Spec
from rig_common.runtime import main as node_main, steady_clock

from .link import Link, LinkParams

LINK_SPECS = {
    "drop": Spec("probability that a message is lost", 0.0, 1.0, True),
    "delay_ms": Spec("fixed delay of every message [ms]", 0.0, 10000.0, True),
    "jitter_ms": Spec("further delay, uniform in [0, jitter_ms] per message [ms]", 0.0, 10000.0, True),
    "pass_first": Spec("messages relayed untouched before the faults start", 0, None, True),
    "seed": Spec("seed of the random losses and jitter", 0, None, True),
}
POLL_S = 0.0002
"""Wall time between deliveries of delayed messages: the resolution of the delay."""


class FaultNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("fault_node", **kwargs)
        self._link: Link[bytes] = Link(DataclassParameters(self, LinkParams(), LINK_SPECS).value)
        self._out = self.create_publisher(JointState, "out", topics.SAMPLE_QOS)
        self.create_subscription(JointState, "in", self._on_message, topics.SAMPLE_QOS, raw=True)
        if self._link.params.delays:
            self.create_timer(POLL_S, self._deliver, clock=steady_clock())
        self.diagnostics = Diagnostics(self, "fault_node: link", "fault_injection", 1_000_000, False, self._status)

    def _on_message(self, raw: bytes) -> None:
        self._link.send(time.monotonic_ns(), raw)
        if not self._link.params.delays:
            self._deliver()

    def _deliver(self) -> None:
        for raw in self._link.due(time.monotonic_ns()):
            self._out.publish(raw)

    def _status(self, now: int) -> tuple[int, list[str], dict[str, str]]:
        link = self._link
        return OK, [], {"received": str(link.sent), "dropped": str(link.dropped), "held": str(len(link))}


def main(args: list[str] | None = None) -> int:
    return node_main("fault_node", FaultNode, args)
