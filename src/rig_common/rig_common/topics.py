"""Every topic of the rig, defined once: name, type, QoS, units, rate (docs/operating.md, "Topics").

Names are relative, so a namespace (`--ros-args -r __ns:=/rig2`) moves the whole graph and
each topic can be remapped (`--ros-args -r encoders:=/lab/encoders`). Only standard
interfaces: values travel in sensor_msgs/JointState, whose named entries plot directly in
PlotJuggler and Foxglove, and whose header carries the stamp used for lockstep pairing.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterEvent
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_parameter_events
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

SAMPLE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
"""The 1-kHz loop: reliable, volatile, and a history of a second (1000 samples): a reader
that falls behind for a moment (a scheduling hiccup, a burst from a bag player) catches up
instead of losing samples, which a depth of 10 did, measurably."""
NEWEST_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
"""What the loop's nodes read the loop's topics with in realtime: the newest sample only. A
reader that fell behind then acts on the present, not on a queue of stale samples (readers
with a second of history turned an overload into latencies of 681 ms, 2026-12-14). In
lockstep they read with SAMPLE_QOS: there every sample must be answered."""
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""/clock: reliable depth 1, as simulators publish it (rclpy's TimeSource reads it best-effort)."""
RECORDER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100_000, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
"""What a recorder (and a graph run's probe) subscribes with: reliable, so compatible with every
publisher of the rig, and a history of 100 s of a 1-kHz topic. A recorder takes each message in
a Python callback; a lockstep loop that outruns it (about 8 messages per step, 700-800 steps/s in
four processes) had it fall 1,000 messages behind, and a history of SAMPLE_QOS's 1,000 then
dropped the oldest unread ones mid-run (a by-hand bag lacked 136 of 2,000 encoder samples). With
this one a recorder slowed by 300 us per message, 1,600 behind at worst, wrote every message
(2026-12-18). The memory is taken only as the backlog grows."""
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)

DISKS = ("disk1", "disk2", "disk3")
MOTOR = ("motor",)
INTERNALS = ("u_lc", "u_dc", "u_nn", "y_m", "e_1", "e_hat1", "e_hat2", "y_d")
"""The controller's internals, and last the reference it answered with (which `replay-controller`
replays: in realtime no stamp tells which one that was)."""
GROUND_TRUTH = ("theta1", "theta2", "theta3", "omega1", "omega2", "omega3", "z1", "z2", "z3")


@dataclass(frozen=True)
class Topic:
    name: str
    msg_type: type
    qos: QoSProfile
    publisher: str
    content: str
    units: str
    rate: str
    names: tuple[str, ...] = ()
    """JointState topics: the entry names of every message."""
    field: str = ""
    """JointState topics: the one filled field ("position" or "effort")."""

    @property
    def type_name(self) -> str:
        """The ROS type name, "pkg/msg/Type", as bags and tools spell it."""
        return f"{self.msg_type.__module__.split('.')[0]}/msg/{self.msg_type.__name__}"


ENCODERS = Topic("encoders", JointState, SAMPLE_QOS, "pendulum_node",
                 f"position = encoder angles of {', '.join(DISKS)}", "rad", "1 kHz", DISKS, "position")
REFERENCE = Topic("reference", JointState, SAMPLE_QOS, "reference_node",
                  "position[0] = y_d (name disk3)", "rad", "1 kHz", DISKS[2:], "position")
COMMAND = Topic("motor/command", JointState, SAMPLE_QOS, "aofc_node",
                "effort[0] = commanded voltage u (name motor)", "V", "1 kHz", MOTOR, "effort")
APPLIED = Topic("motor/applied", JointState, SAMPLE_QOS, "actuator_node",
                "effort[0] = applied voltage g(u) (name motor)", "V", "1 kHz", MOTOR, "effort")
INTERNALS_TOPIC = Topic("controller/internals", JointState, SAMPLE_QOS, "aofc_node",
                        f"position = {', '.join(INTERNALS)}", "V (u_*), rad (y_m, e_1, e_hat1, y_d), rad/s (e_hat2)",
                        "1 kHz", INTERNALS, "position")
GROUND_TRUTH_TOPIC = Topic("pendulum/ground_truth", JointState, SAMPLE_QOS, "pendulum_node",
                           f"position = {', '.join(GROUND_TRUTH)}: the plant's physical state (for analysis, "
                           "e.g. Phi of (37); the controller never reads it)", "rad, rad/s", "1 kHz",
                           GROUND_TRUTH, "position")
CLOCK = Topic("/clock", Clock, CLOCK_QOS, "pendulum_node", "simulated time (lockstep only)", "s", "1 kHz sim")
DIAGNOSTICS = Topic("/diagnostics", DiagnosticArray, DIAGNOSTICS_QOS, "every node",
                    "each node's health: samples, period and latency p50/p99/max, deadline misses, rejected "
                    "and stale input; amplifier watchdog; NN weight norms and tracking errors",
                    "us, ms, rad (in the values)", "1 Hz (lockstep: sim), and at once on a watchdog trip")
PARAMETER_EVENTS = Topic("/parameter_events", ParameterEvent, qos_profile_parameter_events, "every node (rclpy)",
                         "each node's parameters as it declares them, and every accepted change; in a bag also "
                         "those of a node that the recorder did not hear declare them (rig_bag.parameter_log)",
                         "as declared", "at start-up and on a change")



def internals_topic(names: tuple[str, ...]) -> Topic:
    """controller/internals as a hosted controller publishes it: its own internals' names, y_d last
    (rig_controllers.controller_node; INTERNALS_TOPIC is the paper's controller's)."""
    entries = (*names, "y_d")
    return replace(INTERNALS_TOPIC, names=entries, content=f"position = {', '.join(entries)}",
                   units="as the controller's")


ALL = (ENCODERS, REFERENCE, COMMAND, APPLIED, INTERNALS_TOPIC, GROUND_TRUTH_TOPIC, CLOCK, DIAGNOSTICS,
       PARAMETER_EVENTS)
SAMPLES = tuple(t for t in ALL if t.names)
"""The 1-kHz JointState topics of the loop."""


def chosen(text: str) -> tuple[Topic, ...]:
    """The topics a comma-separated list of rig topic names picks (empty: all of them), in the order
    of ALL; ValueError naming any that is not a rig topic (as a node's ``topics`` parameter)."""
    names = [name.strip() for name in text.split(",") if name.strip()]
    known = {t.name for t in ALL}
    unknown = [name for name in names if name not in known]
    if unknown:
        raise ValueError(f"topics: not rig topics: {unknown}; choose from {sorted(known)}")
    return tuple(t for t in ALL if not names or t.name in names)


def markdown_table() -> str:
    """The topic table of docs/operating.md, generated from the definitions above."""
    rows = ["| topic | type | publisher | content | units | rate | QoS |", "|---|---|---|---|---|---|---|"]
    for t in ALL:
        qos = f"{t.qos.reliability.name.lower()}, keep_last {t.qos.depth}, {t.qos.durability.name.lower()}"
        rows.append(f"| `{t.name}` | {t.type_name} | {t.publisher} | {t.content} | {t.units} "
                    f"| {t.rate} | {qos} |")
    return "\n".join(rows)
