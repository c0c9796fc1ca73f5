"""Run one of the graph's node classes under an executor loop of the benchmark's choosing.

``python bench/node_shim.py LOOP MODULE [--ros-args ...]`` with LOOP one of

- ``single``: ``SingleThreadedExecutor.spin()``, exactly what ``dp_graph.ros.main`` does;
- ``events``: ``EventsExecutor.spin()``, what ``DP_EXECUTOR=events`` does;
- ``events_once``: ``EventsExecutor`` driven by ``spin_once(timeout_sec=0.5)`` in a
  loop. rclpy 7.1.6's ``EventsExecutor.spin()`` busy-waits (a full core per idle
  node, measured by ``run_bench.py``); its ``spin_once`` with a timeout blocks.

- ``events_topic_run_until`` (``dp_sim.vehicle_sim`` only): ``events_once``, with
  the simulator's lock-step pause driven by a topic instead of the
  ``async def`` ``/dp/sim/run_until`` service, which rclpy 7.1.6's
  EventsExecutor cannot run: ``/bench/sim/run_until`` (std_msgs/UInt64, the
  target step) in, ``/bench/sim/paused`` (the step reached) out, both
  transient-local. A subclass adds these; the stepping itself is the node's own.

- ``recorder_before`` (``dp_bringup.recorder`` only): the recorder with the plain
  per-message path that its fast path replaces, to compare the two in one
  benchmark run: ``events_once``, ``clock.now()`` stamps, and rosbags' own
  ``Writer.write`` (``BagWriter(fast=False)``); the same node otherwise.

The node classes are imported and constructed as they are; nothing of theirs is
changed. This exists only so that the benchmark can measure what a different
executor loop in ``dp_graph.ros.main`` would give, before anyone changes it.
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
    "dp_bringup.recorder": "RecorderNode",
}


RUN_UNTIL_TOPIC = "/bench/sim/run_until"
PAUSED_TOPIC = "/bench/sim/paused"


def topic_run_until(cls):
    """``VehicleSimNode`` with a synchronous, topic-driven ``run_until`` beside its service."""
    from rclpy.task import Future
    from std_msgs.msg import UInt64

    from dp_graph import ros

    class TopicRunUntil(cls):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self._bench_paused = self.create_publisher(UInt64, PAUSED_TOPIC, ros.QOS_LATCHED)
            self.create_subscription(UInt64, RUN_UNTIL_TOPIC, self._bench_run_until, ros.QOS_LATCHED)

        def _bench_run_until(self, msg) -> None:
            target = int(msg.data)
            if target < self.k or (self.final_step is not None and target > self.final_step):
                return
            future = Future()
            future.add_done_callback(lambda _f: self._bench_paused.publish(UInt64(data=self.k)))
            self._waiters.append((target, future))
            self._limit = target
            self._advance()

    return TopicRunUntil


def recorder_before(cls):
    """``RecorderNode`` with the plain per-message path (see the module docstring)."""

    class RecorderBefore(cls):
        def __init__(self, **kwargs):
            import gc

            super().__init__(**kwargs)
            gc.unfreeze()

        def _record(self, topic: str, msgtype: str) -> None:
            from dp_bringup.recorder import QOS_RECORD, QOS_RECORD_VOLATILE, message_class

            self.bag.fast = False
            self.bag.add_topic(topic, msgtype)
            clock = self.get_clock()
            write = self.bag.write

            def callback(data: bytes, topic=topic) -> None:
                write(topic, clock.now().nanoseconds, data)

            qos = QOS_RECORD_VOLATILE if topic in self._volatile else QOS_RECORD
            self._subs[topic] = self.create_subscription(message_class(msgtype), topic, callback, qos, raw=True)

    return RecorderBefore


def main(argv: list[str]) -> int:
    loop, module = argv[1], argv[2]
    cls = getattr(importlib.import_module(module), CLASSES[module])
    if loop == "events_topic_run_until":
        if module != "dp_sim.vehicle_sim":
            raise SystemExit("events_topic_run_until is for dp_sim.vehicle_sim only")
        cls = topic_run_until(cls)
        loop = "events_once"
    elif loop == "recorder_before":
        if module != "dp_bringup.recorder":
            raise SystemExit("recorder_before is for dp_bringup.recorder only")
        cls = recorder_before(cls)
        loop = "events_once"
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
