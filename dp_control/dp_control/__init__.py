"""ROS 2 nodes of the motion-control side: navigation, motion controller, allocator, fault manager.

Each node is plumbing around :mod:`dp_core`: parameters in, msg -> array ->
core -> msg out. No control math lives here.
"""
