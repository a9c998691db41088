"""`rig_container NODE [NODE ...] [--ros-args ...]`: several of the rig's nodes in one process,
as a ROS 2 component container runs them: each node with its own name, parameters and topics,
all in the process's one executor, the process scheduled once (rig_common.executable.run_nodes).

    rig_container pendulum_node actuator_node --ros-args -p rt_priority:=50
    rig_container aofc_node reference_node --ros-args -p rt_priority:=50

A ``-p`` or a params file's ``/**`` section reaches every node of the process; a section named
after one node, or a remapping prefixed with its name (``-r aofc_node:encoders:=/lab/enc``),
reaches that node only. The process's run ends with the first of its nodes' runs to end (the
plant's, after max_steps), as in one process.
"""
from __future__ import annotations

import importlib
import sys

from rig_common import params_file
from rig_common.executable import run_nodes
from rig_common.nodes import BY_NAME, RIG_NODES

NAME = "rig_container"
def node_class(name: str) -> type:
    """The node class of one rig node name."""
    module, _, cls = BY_NAME[name].node_class.partition(":")
    return getattr(importlib.import_module(module), cls)


def main(args: list[str] | None = None) -> int:
    argv = sys.argv if args is None else args
    user_arguments, _ = params_file.split_arguments(argv[1:])
    names = [a for a in user_arguments if not a.startswith("-")]
    unknown = [n for n in names if n not in RIG_NODES]
    if unknown or not names or len(set(names)) != len(names):
        if not names and any(a in ("-h", "--help") for a in user_arguments):
            print(f"usage: {NAME} NODE [NODE ...] [--ros-args ...]\n\n{__doc__.split(chr(10) * 2)[0]}\n\n"
                  f"NODE: {', '.join(RIG_NODES)}; {NAME} NODE --help lists a node's parameters")
            return 0
        what = (f"not rig nodes: {unknown}" if unknown else "a node named twice" if names else "no node named")
        print(f"{NAME}: error: {what}; name one or more of {', '.join(RIG_NODES)}", file=sys.stderr)
        return 2
    return run_nodes(NAME, [node_class(n) for n in names], argv)


if __name__ == "__main__":
    sys.exit(main())
