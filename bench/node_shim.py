"""Run one of the graph's node classes under an executor loop of the benchmark's choosing.

``python bench/node_shim.py LOOP MODULE [--ros-args ...]`` with LOOP one of

- ``single``: ``SingleThreadedExecutor.spin()``, exactly what ``dp_control.ros.main`` does;
- ``events``: ``EventsExecutor.spin()``, what ``DP_EXECUTOR=events`` does;
- ``events_once``: ``EventsExecutor`` driven by ``spin_once(timeout_sec=0.5)`` in a
  loop. rclpy 7.1.6's ``EventsExecutor.spin()`` busy-waits (a full core per idle
  node, measured by ``run_bench.py``); its ``spin_once`` with a timeout blocks.

The node classes are imported and constructed as they are; nothing of theirs is
changed. This exists only so that the benchmark can measure what a different
executor loop in ``dp_control.ros.main`` would give, before anyone changes it.
"""

from __future__ import annotations

import importlib
import os
import sys

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy  # noqa: E402

CLASSES = {
    "dp_sim.vehicle_sim": "VehicleSimNode",
    "dp_control.navigation": "NavigationNode",
    "dp_control.motion_controller": "MotionControllerNode",
    "dp_control.allocator": "AllocatorNode",
    "dp_control.fault_manager": "FaultManagerNode",
    "dp_sim.recorder": "RecorderNode",
}


def main(argv: list[str]) -> int:
    loop, module = argv[1], argv[2]
    cls = getattr(importlib.import_module(module), CLASSES[module])
    rclpy.init(args=[argv[0], *argv[3:]])
    node = cls()
    if loop == "single":
        executor = rclpy.executors.SingleThreadedExecutor()
    elif loop in ("events", "events_once"):
        from rclpy.experimental import EventsExecutor

        executor = EventsExecutor()
    else:
        raise SystemExit(f"unknown loop {loop!r}")
    executor.add_node(node)
    try:
        if loop == "events_once":
            while rclpy.ok():
                executor.spin_once(timeout_sec=0.5)
        else:
            executor.spin()
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
