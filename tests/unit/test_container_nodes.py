"""rig_container's table of nodes, without starting it (the container itself: tests/system/test_container.py)."""
from aofc_rig.graph import container
from rig_common import nodes


def test_the_container_knows_every_rig_node_executable():
    from rig_common.node import RigNode

    assert all(issubclass(container.node_class(name), RigNode) for name in nodes.RIG_NODES)
