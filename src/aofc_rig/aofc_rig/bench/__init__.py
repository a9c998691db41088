"""`rig bench`: this machine's wall-clock figures of the loop, each beside its floor."""
