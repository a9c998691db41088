"""The project's node executables, in one table: each node's name (also its executable's), its
package, its class (``module:Class``), the parameter file its package installs (config/), whether
it is part of the closed loop, and the order in which a graph run starts it. Every list of nodes
(params-file checks, graph runs, rig_container, `rig config`, the tests) is read from here."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class NodeSpec:
    name: str
    package: str
    node_class: str
    """``module:Class`` of the node (its executable's main builds it)."""
    config: str | None
    """File name under the package's config/ (written by `rig config`), or None: no parameter file."""
    in_loop: bool
    """Part of the 1-kHz loop: scheduled at the loop's priority in realtime runs."""
    start: int | None
    """Place in a graph run's start order (everything downstream first, the plant, which sends the
    first sample, last); None: not started by a graph run (the live view's bridge starts apart)."""


NODES = (  # name, package, node_class, config, in_loop, start
    NodeSpec("recorder_node", "rig_bag", "rig_bag.recorder_node:RecorderNode", None, False, 0),
    NodeSpec("reference_node", "reference_gen", "reference_gen.reference_node:ReferenceNode", "reference.yaml",
             True, 1),
    NodeSpec("fault_node", "pendulum_sim", "pendulum_sim.fault_node:FaultNode", "fault.yaml", False, 2),
    NodeSpec("aofc_node", "aofc_controller", "aofc_controller.aofc_node:AofcNode", "aofc.yaml", True, 3),
    NodeSpec("actuator_node", "pendulum_sim", "pendulum_sim.actuator_node:ActuatorNode", "actuator.yaml", True, 4),
    NodeSpec("pendulum_node", "pendulum_sim", "pendulum_sim.pendulum_node:PendulumNode", "pendulum.yaml", True, 5),
    NodeSpec("controller_node", "rig_controllers", "rig_controllers.controller_node:ControllerNode", None, False,
             None),
    NodeSpec("foxglove_node", "rig_foxglove", "rig_foxglove.foxglove_node:FoxgloveNode", "foxglove.yaml", False,
             None),
)
BY_NAME = {spec.name: spec for spec in NODES}
KNOWN_NODES = tuple(spec.name for spec in NODES)
"""Every node executable of the project: the rig's and the live view's bridge."""
RIG_NODES = tuple(spec.name for spec in sorted((s for s in NODES if s.start is not None), key=lambda s: s.start))
"""The nodes a graph run (and rig_container) can run, in start order."""
LOOP_NODES = tuple(name for name in reversed(RIG_NODES) if BY_NAME[name].in_loop)
"""The loop's nodes as the signal flows from the plant: pendulum, actuator, controller, reference."""
