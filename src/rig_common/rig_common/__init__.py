"""ROS 2 glue shared by the rig nodes: topics, QoS, parameters, node entry points."""
