"""ROS 2: the nodes, the message bridge and the ROS-parameter adapter of the settings."""
