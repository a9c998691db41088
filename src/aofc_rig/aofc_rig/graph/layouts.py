"""How a realtime graph run's processes are arranged and scheduled: which of the rig's nodes share
a process (``--layout``), and the SCHED_FIFO priorities of the loop and of its observers. No
imports but the node table: `rig --help` reads them."""
from rig_common.nodes import LOOP_NODES

LAYOUTS = {4: tuple((name,) for name in LOOP_NODES),
           2: (("pendulum_node", "actuator_node"), ("aofc_node", "reference_node")),
           1: (LOOP_NODES,)}
"""The loop's nodes by process (``--layout N``): one process each, as a user starts them by hand;
the rig's side (plant and amplifier) and the controller's side; all four in one process."""
DEFAULT_LAYOUT = 1
"""Process runs put the loop in one process of its own by default: measured with the recorder's
process beside it (three 30-s realtime runs each, quiet / beside two CPU hogs, 2-core VM), it
answered 95.1-99.6% / 99.55-99.65% of its samples on time with every bag complete, against
94.1-98.5% / 94.0-97.7% in two processes and 79.5-94.5% / 82.5-94.4% in four, whose recorder
lost up to 14,120 messages; four processes and the recorder need more than this machine's two
cores (docs/performance.md, "Real time")."""
LOOP_PRIORITY = 50
"""SCHED_FIFO priority of the loop's node processes in realtime runs: ros2_control's controller
manager default (its thread_priority). Scheduling was measured the largest single lever here
(docs/performance.md, "Real time")."""
OBSERVER_PRIORITY = 40
"""SCHED_FIFO priority of the recorder of a realtime process run: below the loop, which preempts
it, above normal work, which then cannot starve it. At normal priority beside two CPU hogs it fell
behind, its reliable subscriptions asked the loop's writers for repairs, which Fast DDS sends from
a normal-priority thread holding the writer's lock, and the loop waited for it: 14-15% on time
instead of 74-86% (docs/performance.md, "Real time")."""
RECORDER = "recorder_node"
"""The node name of the recorder (rig_bag.recorder_node), an observer a loop node waits for by name."""
PROBE_NODE = "rig_probe"
"""The node name of the probe in the `rig` process (aofc_rig.graph.probe), the other such observer."""
