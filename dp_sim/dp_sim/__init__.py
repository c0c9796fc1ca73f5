"""ROS 2 simulation side: the vehicle simulator node and the ``dp-run`` scenario runner."""
