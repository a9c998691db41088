"""How a bag is stored, as `ros2 bag record` names it: the chunk compression by storage preset, and
the limits at which a bag is split into a new file (rig_bag.bag writes them). Kept free of heavy
imports: the `rig` command's arguments list them."""

PRESETS = ("none", "lz4", "zstd_fast")
"""Named as rosbag2_storage_mcap names its presets (`none`: chunks uncompressed; `zstd_fast`: zstd
chunks), and `lz4`, which rosbag2 has no preset for (its storage config's `compression: Lz4`)."""
DEFAULT_PRESET = "zstd_fast"
"""Measured (docs/bags.md, "Compression"): 3.3 times smaller than `none` at 0.1 us more a message."""
