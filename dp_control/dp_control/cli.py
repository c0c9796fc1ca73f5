"""``dp-fault`` and ``dp-setpoint``: talk to a running graph from a shell or a script.

Both use the domain of the environment (``ROS_DOMAIN_ID``), like any ROS tool,
and loopback-only discovery unless ``ROS_AUTOMATIC_DISCOVERY_RANGE`` says
otherwise.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import threading
import time

from dp_control import ros  # sets the discovery range before rclpy loads

import rclpy  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from dp_interfaces.srv import SetThrusterFault  # noqa: E402


class _Session:
    """A short-lived node spun in a background thread."""

    def __init__(self, name: str):
        rclpy.init()
        self.node = rclpy.create_node(name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def wait(self, predicate, timeout: float) -> bool:
        event = threading.Event()
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                return False
            event.wait(0.01)
        return True

    def close(self) -> None:
        # Stop the spin thread before anything it uses is destroyed.
        self.executor.shutdown(timeout_sec=1.0)
        self.thread.join(timeout=5.0)
        self.node.destroy_node()
        rclpy.shutdown()


def format_matrix(values, names, columns=("X", "Y", "N")) -> str:
    """``B†`` (row-major, one row per thruster) as an aligned table."""
    width = max(len(n) for n in names)
    lines = [" " * width + "".join(f"{c:>11}" for c in columns)]
    for i, name in enumerate(names):
        row = values[i * len(columns):(i + 1) * len(columns)]
        lines.append(f"{name:<{width}}" + "".join(f"{v:11.5f}" for v in row))
    return "\n".join(lines)


def fault_main(argv: list[str] | None = None) -> int:
    """``dp-fault THRUSTER [--restore]``: fail (or restore) a thruster through the fault manager."""
    parser = argparse.ArgumentParser(prog="dp-fault", description="Accommodate a thruster failure: swap B and B-dagger in the allocator.")
    parser.add_argument("thruster", help="thruster name (e.g. stern_port) or decimal index")
    parser.add_argument("--restore", action="store_true", help="restore the thruster instead")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the fault manager (default 10)")
    args = parser.parse_args(argv)
    session = _Session("dp_fault")
    try:
        client = session.node.create_client(SetThrusterFault, ros.SRV_FAULT)
        if not session.wait(client.service_is_ready, args.timeout):
            print(f"dp-fault: no fault manager ({ros.SRV_FAULT}) on ROS_DOMAIN_ID={_domain()} within {args.timeout} s", file=sys.stderr)
            return 3
        future = client.call_async(SetThrusterFault.Request(thruster=args.thruster, failed=not args.restore))
        if not session.wait(future.done, args.timeout):
            print("dp-fault: the fault manager did not answer", file=sys.stderr)
            return 3
        reply = future.result()
    finally:
        session.close()
    print(f"success: {reply.success}")
    print(f"message: {reply.message}")
    print("healthy: " + ", ".join(f"{n}={'yes' if h else 'NO'}" for n, h in zip(reply.names, reply.healthy)))
    print(f"fully actuated: {reply.fully_actuated}")
    print(f"B-dagger ({len(reply.names)} x 3, rows thrusters, columns X, Y, N):")
    print(format_matrix(list(reply.b_pinv), list(reply.names)))
    return 0 if reply.success else 1


def _domain() -> str:
    return os.environ.get("ROS_DOMAIN_ID", "0")


def setpoint_main(argv: list[str] | None = None) -> int:
    """``dp-setpoint N E PSI_DEG``: publish a set-point and wait for the controller to take it."""
    parser = argparse.ArgumentParser(prog="dp-setpoint", description="Publish a position set-point on /dp/setpoint.")
    parser.add_argument("n", type=float, help="north position (m)")
    parser.add_argument("e", type=float, help="east position (m)")
    parser.add_argument("psi_deg", type=float, help="heading (deg)")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the controller's acknowledgement")
    args = parser.parse_args(argv)
    if not all(math.isfinite(v) for v in (args.n, args.e, args.psi_deg)):
        parser.error("N, E and PSI_DEG must be finite numbers")
    session = _Session("dp_setpoint")
    try:
        acks = []
        session.node.create_subscription(PoseStamped, ros.TOPIC_SETPOINT_ACTIVE, acks.append, ros.QOS_LATCHED)
        pub = session.node.create_publisher(PoseStamped, ros.TOPIC_SETPOINT, ros.QOS_LATCHED)
        msg = PoseStamped()
        msg.header.stamp = session.node.get_clock().now().to_msg()
        msg.header.frame_id = ros.WORLD_FRAME
        msg.pose.position.x, msg.pose.position.y = args.n, args.e
        q = msg.pose.orientation
        q.x, q.y, q.z, q.w = ros.yaw_to_quaternion(math.radians(args.psi_deg))
        # The controller's subscription is volatile: publish once it is matched.
        if not session.wait(lambda: pub.get_subscription_count() > 0, args.timeout):
            print(f"dp-setpoint: no controller subscribed to {ros.TOPIC_SETPOINT} on ROS_DOMAIN_ID={_domain()}", file=sys.stderr)
            return 3
        pub.publish(msg)
        taken = session.wait(lambda: any(a.header.stamp == msg.header.stamp and a.pose == msg.pose for a in acks), args.timeout)
    finally:
        session.close()
    if not taken:
        print("dp-setpoint: the controller did not acknowledge the set-point (rejected? see its log)", file=sys.stderr)
        return 1
    print(f"set-point n={args.n} m e={args.e} m psi={args.psi_deg} deg acknowledged by the controller")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(fault_main())
