"""ROS 2 nodes of the graph: thin wrappers around the ROS-free model library."""
