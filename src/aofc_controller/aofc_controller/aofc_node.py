"""aofc_node: the paper's named executable, rig_controllers.controller_node hosting ``aofc`` (one
controller step (15) per encoder sample; u and its internals u_lc, u_dc, u_nn, y_m, e_1, ê, y_d
published). Its status has, besides the timing figures and the rejected inputs, the NN weight
norms and, over the statistics window, the RMS of the model-following error e_1 = y_m − y and of
the NN's teaching signal (its view of Φ − u_nn). In a graph run this node hosts whichever
controller the run's ``--controller`` names (``-p controller:=NAME``): the loop's controller slot.
"""
from __future__ import annotations

from rig_controllers.controller_node import ControllerNode

from rig_common.executable import main as node_main


class AofcNode(ControllerNode):
    NAME = "aofc_node"
    DIAGNOSTIC = ("controller", "aofc_controller")


def main(args: list[str] | None = None) -> int:
    return node_main(AofcNode.NAME, AofcNode, args)
