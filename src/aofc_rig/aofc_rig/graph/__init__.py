"""Running the rig's node graph: its plan, the nodes in this process or as processes, the
probe and the recorder's check of a run, the Foxglove bridge beside it."""
