"""Controllers hosted by the rig: the interface, finding them by name, a PID, and the node that hosts any of them."""
