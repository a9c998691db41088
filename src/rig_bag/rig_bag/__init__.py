"""Recording the rig into rosbag2-compatible MCAP bags."""
