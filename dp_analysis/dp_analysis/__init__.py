"""Offline analysis, without ROS: bags in, numbers, figures and reports out.

Bag reading and writing, replay, plots and animation, and the experiments with
their reports (the paper's runs, the allocation methods, fault detection,
capability, identification). Nothing here imports rclpy; a run through the
graph is ``dp-run`` as a subprocess, and republishing a bag is
:mod:`dp_bringup.republish`.
"""
