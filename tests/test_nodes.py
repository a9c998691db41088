"""Each node on its own: parameters, remapping, bad input, the amplifier watchdog.

Every wait is on an event (a message, a counter) with a generous deadline; nothing sleeps."""
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter

from conftest import REPO
from rig_common import messages, topics
from rig_common.runtime import make_executor, spin_until


class Harness:
    """One executor with the nodes under test and a peer node to publish and listen."""

    def __init__(self, *nodes: Node) -> None:
        self.peer = Node("test_peer")
        self.nodes = [*nodes, self.peer]
        self.executor = make_executor()
        for node in self.nodes:
            self.executor.add_node(node)
        self.received: dict[str, list] = {}

    def listen(self, topic, names, field) -> list:
        got = self.received.setdefault(topic.name, [])
        messages.subscribe(self.peer, topic, names, field, lambda ns, v: got.append((ns, v)), lambda reason: None)
        return got

    def writer(self, topic, names, field) -> messages.JointStateWriter:
        return messages.JointStateWriter(self.peer, topic, names, field)

    def until(self, condition, timeout_s: float = 10.0) -> bool:
        return spin_until(self.executor, condition, timeout_s)

    def close(self) -> None:
        for node in self.nodes:
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()


@pytest.fixture
def harness(ros):
    made = []

    def make(*nodes):
        made.append(Harness(*nodes))
        return made[-1]
    yield make
    for h in made:
        h.close()


def actuator(**params):
    from pendulum_sim.actuator_node import ActuatorNode

    return ActuatorNode(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def test_watchdog_drops_to_zero_volts_and_recovers(harness):
    node = actuator(mode="realtime", timeout_ms=100.0)  # long enough that a loaded CI host does not trip it early
    h = harness(node)
    applied = h.listen(topics.APPLIED, topics.MOTOR, "effort")
    statuses = []
    h.peer.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name,
                               lambda m: statuses.extend(m.status), topics.DIAGNOSTICS.qos)
    command = h.writer(topics.COMMAND, topics.MOTOR, "effort")
    assert h.until(lambda: command.subscribers() >= 1 and node.count_subscribers(topics.APPLIED.name) >= 1)

    command.publish(1, [1.0])
    assert h.until(lambda: any(v == (0.9,) for _, v in applied))  # 1.0 V − 0.1 V dead zone
    last_command = time.monotonic()
    assert h.until(lambda: applied[-1][1] == (0.0,)), "no 0 V after the commands stopped"
    assert time.monotonic() - last_command >= 0.100
    assert node.tripped and node.counts["watchdog_trips"] == 1
    assert h.until(lambda: any(s.level == DiagnosticStatus.ERROR for s in statuses))

    command.publish(2, [0.5])
    assert h.until(lambda: applied[-1] == (2, (0.4,))), "control did not resume"
    assert not node.tripped
    assert h.until(lambda: statuses[-1].level == DiagnosticStatus.OK)


def test_non_finite_commands_give_zero_volts_and_are_counted(harness):
    node = actuator(mode="lockstep")
    h = harness(node)
    applied = h.listen(topics.APPLIED, topics.MOTOR, "effort")
    command = h.writer(topics.COMMAND, topics.MOTOR, "effort")
    assert h.until(lambda: command.subscribers() >= 1 and node.count_subscribers(topics.APPLIED.name) >= 1)
    for ns, u in ((10, math.nan), (11, math.inf), (12, 0.6)):
        command.publish(ns, [u])
    assert h.until(lambda: len(applied) == 3)
    assert applied == [(10, (0.0,)), (11, (0.0,)), (12, (0.5,))]
    assert node.counts["non_finite"] == 2


def test_controller_rejects_malformed_samples_and_keeps_running(harness):
    from aofc_controller.aofc_node import AofcNode

    node = AofcNode(parameter_overrides=[Parameter("mode", value="lockstep")])
    h = harness(node)
    commands = h.listen(topics.COMMAND, topics.MOTOR, "effort")
    wrong_names = h.writer(topics.ENCODERS, ("a", "b", "c"), "position")
    too_short = h.writer(topics.ENCODERS, topics.DISKS[:2], "position")
    samples = h.writer(topics.ENCODERS, topics.DISKS, "position")
    reference = h.writer(topics.REFERENCE, topics.DISKS[2:], "position")
    assert h.until(lambda: samples.subscribers() >= 1 and reference.subscribers() >= 1
                   and node.count_subscribers(topics.COMMAND.name) >= 1)
    wrong_names.publish(0, [0.0, 0.0, 0.0])
    too_short.publish(0, [0.0, 0.0])
    assert h.until(lambda: node.counts["malformed"] == 2)
    samples.publish(0, [0.0, 0.0, 0.0])
    reference.publish(0, [1.0])
    assert h.until(lambda: len(commands) == 1)
    assert commands[0] == (0, (0.67,))  # u = u_lc = K1·e_d at the first sample
    assert node.counts["steps"] == 1


def test_topics_are_remappable(ros):
    from aofc_controller.aofc_node import AofcNode

    node = AofcNode(cli_args=["--ros-args", "-r", "encoders:=/lab/encoders", "-r", "motor/command:=/lab/u"])
    try:
        subscribed = {s.topic_name for s in node.subscriptions}
        published = {p.topic_name for p in node.publishers}
        assert "/lab/encoders" in subscribed and "/reference" in subscribed
        assert "/lab/u" in published and "/controller/internals" in published
    finally:
        node.destroy_node()


def test_run_time_parameter_changes_are_validated(ros):
    from pendulum_sim.pendulum_node import PendulumNode
    from reference_gen.reference_node import ReferenceNode

    from aofc_controller.aofc_node import AofcNode

    ref = ReferenceNode()
    controller = AofcNode()
    plant = PendulumNode(parameter_overrides=[Parameter("mode", value="lockstep")])
    try:
        assert not ref.set_parameters([Parameter("amplitude", value=1e6)])[0].successful  # out of range
        assert not ref.set_parameters([Parameter("shape", value="triangle")])[0].successful  # refused by the core
        assert ref.set_parameters([Parameter("amplitude", value=3.0)])[0].successful
        assert ref._params.value.amplitude == 3.0
        assert not controller.set_parameters([Parameter("k_zero", value=100.0)])[0].successful  # (27) unstable
        assert controller.set_parameters([Parameter("use_nn", value=False)])[0].successful
        assert not controller._controller.params.use_nn
        result = plant.set_parameters([Parameter("J1", value=0.02)])[0]
        assert not result.successful and "read-only" in result.reason
        descriptor = plant.describe_parameter("J1")
        assert descriptor.read_only and descriptor.floating_point_range[0].from_value == 0.0
        assert "inertia" in descriptor.description
    finally:
        for node in (ref, controller, plant):
            node.destroy_node()


BIN = Path(sys.executable).parent


@pytest.mark.parametrize("exe, args, name", [
    ("pendulum_node", ["-p", "J1:=-1.0"], "J1"),                 # outside the descriptor's range
    ("actuator_node", ["-p", "u_lim:=0.05"], "u_lim"),           # in range, refused by the core (≤ dead zone)
    ("aofc_node", ["-p", "gamma_m:=0.0"], "gamma_m"),
    ("aofc_node", ["-p", "k_zero:=100.0"], "Hurwitz"),            # refused by the design, not the dataclass
    ("reference_node", ["-p", "shape:=triangle"], "shape"),
    ("pendulum_node", ["-p", "mode:=fast"], "mode"),
    ("aofc_node", ["-p", "use_dc:=3"], "use_dc"),                 # wrong type
])
def test_invalid_start_up_parameter_exits_with_one_line(exe, args, name):
    out = subprocess.run([str(BIN / exe), "--ros-args", *args], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and name in lines[0], out.stderr
    assert "Traceback" not in out.stderr


CONFIG_FILES = [("pendulum_sim", "pendulum.yaml", "pendulum_sim.pendulum_node", "PendulumNode"),
                ("pendulum_sim", "actuator.yaml", "pendulum_sim.actuator_node", "ActuatorNode"),
                ("aofc_controller", "aofc.yaml", "aofc_controller.aofc_node", "AofcNode"),
                ("reference_gen", "reference.yaml", "reference_gen.reference_node", "ReferenceNode")]


@pytest.mark.parametrize("package, filename, module, cls", CONFIG_FILES)
def test_config_files_list_every_declared_parameter_with_its_default(ros, package, filename, module, cls):
    import importlib

    path = REPO / "src" / package / "config" / filename
    node = getattr(importlib.import_module(module), cls)(cli_args=["--ros-args", "--params-file", str(path)])
    try:
        declared = {n: p.value for n, p in node._parameters.items()
                    if n not in ("use_sim_time", "start_type_description_service")}
        in_file = yaml.safe_load(path.read_text())[node.get_name()]["ros__parameters"]
        assert in_file == declared
        for name in declared:
            assert node.describe_parameter(name).description, name
    finally:
        node.destroy_node()
