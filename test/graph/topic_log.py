"""``python topic_log.py OUT.jsonl [--no-allocation] [--commands]``: log the drives' side of a split run, one JSON line each.

Run inside a network namespace beside ``vehicle_sim`` (test_netns.py): what the
thrusters did during a partition is seen where they are, not across the link.
Logs the applied force and the state (local to the simulator), and, unless
``--no-allocation``, the allocation (from across the link when the allocator is
on the other side). ``--commands`` also logs the thruster commands as the drives
get them (subscribed as the simulator does, ``QOS_CONTROL_LIVE``): their age on
arrival is the control path's latency over the link.
Each line: ``{"topic", "t" (the message stamp, s), "recv" (time.time()), ...}``.
Ends on SIGINT/SIGTERM.
"""

from __future__ import annotations

import json
import signal
import sys
import time

import rclpy
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException

from dp_graph import contract, names
from dp_interfaces.msg import AllocationStatus, ThrusterCommand


def main(path: str, allocation: bool = True, commands: bool = False) -> int:
    rclpy.init()
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    node = rclpy.create_node("topic_log")
    out = open(path, "w", buffering=1)

    def stamp(msg) -> float:
        return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9

    def on_force(msg):
        out.write(json.dumps({"topic": "force", "t": stamp(msg), "recv": time.time(), "force": list(msg.force)}) + "\n")

    def on_odom(msg):
        p = msg.pose.pose.position
        out.write(json.dumps({"topic": "odom", "t": stamp(msg), "recv": time.time(), "n": p.x, "e": p.y}) + "\n")

    def on_allocation(msg):
        out.write(
            json.dumps(
                {"topic": "allocation", "t": stamp(msg), "recv": time.time(), "effectiveness": list(msg.effectiveness)}
            )
            + "\n"
        )

    def on_command(msg):
        out.write(json.dumps({"topic": "command", "t": stamp(msg), "recv": time.time()}) + "\n")

    node.create_subscription(ThrusterCommand, names.TOPIC_SIM_FORCE, on_force, contract.QOS_STEP)
    if allocation:
        node.create_subscription(AllocationStatus, names.TOPIC_ALLOCATION, on_allocation, contract.QOS_STEP)
    if commands:
        node.create_subscription(ThrusterCommand, names.TOPIC_THRUSTER_CMD, on_command, contract.QOS_CONTROL_LIVE)
    node.create_subscription(Odometry, names.TOPIC_SIM_ODOM, on_odom, contract.QOS_STEP)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    out.close()
    return 0


if __name__ == "__main__":
    args = sys.argv[1:]
    sys.exit(main(args[0], allocation="--no-allocation" not in args, commands="--commands" in args))
