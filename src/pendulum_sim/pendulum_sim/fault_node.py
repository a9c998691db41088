"""fault_node: a faulty link for fault injection. It relays sensor_msgs/JointState from `in`
to `out`, as serialized, losing, delaying and jittering messages (pendulum_sim.link).

Put it between two nodes by remapping, e.g. between the encoders and the controller:
    fault_node --ros-args -r in:=encoders -r out:=faulty/encoders -p drop:=0.05
    aofc_node --ros-args -r encoders:=faulty/encoders
Its /diagnostics status counts what it relayed, lost and holds.
"""
from __future__ import annotations

import time

from sensor_msgs.msg import JointState

from rig_common import topics
from rig_common.executable import main as node_main
from rig_common.health import OK
from rig_common.node import Group, RigNode, Status
from rig_common.runtime import steady_clock

from .link import Link, LinkParams

POLL_S = 0.0002
"""Wall time between deliveries of delayed messages: the resolution of the delay."""


class FaultNode(RigNode):
    PARAMETERS = (Group(LinkParams),)
    DIAGNOSTIC = ("link", "fault_injection")

    def __init__(self, **kwargs) -> None:
        super().__init__("fault_node", **kwargs)
        self._link: Link[bytes] = Link(self.params(LinkParams))
        self._out = self.create_publisher(JointState, "out", topics.SAMPLE_QOS)
        self.create_subscription(JointState, "in", self._on_message, topics.SAMPLE_QOS, raw=True)
        if self._link.params.delays:
            self.create_timer(POLL_S, self._deliver, clock=steady_clock())

    def _on_message(self, raw: bytes) -> None:
        self._link.send(time.monotonic_ns(), raw)
        if not self._link.params.delays:
            self._deliver()

    def _deliver(self) -> None:
        for raw in self._link.due(time.monotonic_ns()):
            self._out.publish(raw)

    def status(self, now: int) -> Status:
        link = self._link
        return OK, [], {"received": str(link.sent), "dropped": str(link.dropped), "held": str(len(link))}


def main(args: list[str] | None = None) -> int:
    return node_main("fault_node", FaultNode, args)
