"""``dp-fault`` and ``dp-setpoint``: talk to a running graph from a shell or a script.

Both use the domain of the environment (``ROS_DOMAIN_ID``), like any ROS tool,
and loopback-only discovery unless ``ROS_AUTOMATIC_DISCOVERY_RANGE`` says
otherwise; ``--namespace NS`` addresses the graph started with ``dp-run
--namespace NS``.

Reliable by construction: each waits until *the node that must act* is
matched (the controller's set-point subscription, the fault manager's
service), found by node name and namespace through the graph API, not merely
any subscriber (the recorder matches first). It then sends once, waits for
the acknowledgement, and sends again while none comes, until ``--timeout``.
A repeated set-point or fault request is idempotent.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import threading
import time

import rclpy  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from dp_graph import ros  # sets the discovery range before rclpy loads
from dp_interfaces.msg import SetpointResult  # noqa: E402
from dp_interfaces.srv import SetThrusterFault  # noqa: E402

from .goto_client import wait_for_goal  # noqa: E402

#: How long one attempt waits for its acknowledgement before sending again (s);
#: doubled per attempt up to the maximum.
FIRST_ATTEMPT_WAIT = 0.5
MAX_ATTEMPT_WAIT = 6.0  # above the fault manager's own allocator_timeout (5 s)


class _Session:
    """A short-lived node spun in a background thread."""

    def __init__(self, name: str, namespace: str = ""):
        rclpy.init()
        self.namespace = ros.namespace_of(namespace)
        self.node = rclpy.create_node(name, namespace=self.namespace or None)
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

    def where(self) -> str:
        return f"ROS_DOMAIN_ID={_domain()}" + (f", namespace {self.namespace}" if self.namespace else ", no namespace")

    def subscriber_matched(self, publisher, topic: str, node_name: str) -> bool:
        """``node_name`` of our namespace subscribes to ``topic``, and our publisher has matched every subscription seen."""
        infos = self.node.get_subscriptions_info_by_topic(self.node.resolve_topic_name(topic))
        ns = self.namespace or "/"
        if not any(i.node_name == node_name and i.node_namespace == ns for i in infos):
            return False
        return publisher.get_subscription_count() >= len(infos)

    def server_matched(self, client, service: str, node_name: str) -> bool:
        """``node_name`` of our namespace serves ``service``, and our client is matched with a server."""
        try:
            served = self.node.get_service_names_and_types_by_node(node_name, self.namespace or "/")
        except Exception:  # noqa: BLE001 - rclpy raises while the node is not discovered yet
            return False
        return any(name == self.node.resolve_service_name(service) for name, _ in served) and client.service_is_ready()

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
        row = values[i * len(columns) : (i + 1) * len(columns)]
        lines.append(f"{name:<{width}}" + "".join(f"{v:11.5f}" for v in row))
    return "\n".join(lines)


def fault_main(argv: list[str] | None = None) -> int:
    """``dp-fault THRUSTER [--restore] [--namespace NS]``: fail (or restore) a thruster through the fault manager."""
    parser = argparse.ArgumentParser(
        prog="dp-fault", description="Accommodate a thruster failure: swap B and B-dagger in the allocator."
    )
    parser.add_argument("thruster", help="thruster name (e.g. stern_port) or decimal index")
    parser.add_argument("--restore", action="store_true", help="restore the thruster instead")
    parser.add_argument(
        "--namespace", default="", metavar="NS", help="namespace of the graph (as given to dp-run --namespace)"
    )
    parser.add_argument(
        "--timeout", type=float, default=10.0, help="seconds to find the fault manager and get its answer (default 10)"
    )
    args = parser.parse_args(argv)
    _check_timeout(parser, args.timeout)
    namespace = _namespace(parser, args.namespace)
    session = _Session("dp_fault", namespace)
    try:
        deadline = time.monotonic() + args.timeout
        client = session.node.create_client(SetThrusterFault, ros.SRV_FAULT)
        manager = ros.NODE_FAULT_MANAGER
        if not session.wait(lambda: session.server_matched(client, ros.SRV_FAULT, manager), args.timeout):
            print(
                f"dp-fault: no fault manager serving {session.node.resolve_service_name(ros.SRV_FAULT)} "
                f"on {session.where()} within {args.timeout:g} s",
                file=sys.stderr,
            )
            return 3
        request = SetThrusterFault.Request(thruster=args.thruster, failed=not args.restore)
        reply, attempts = None, 0
        wait = FIRST_ATTEMPT_WAIT * 4  # the manager itself waits on the allocator
        while reply is None and time.monotonic() < deadline:
            attempts += 1
            future = client.call_async(request)
            if session.wait(future.done, min(wait, max(0.0, deadline - time.monotonic()))):
                reply = future.result()
            else:
                client.remove_pending_request(future)
                wait = min(2 * wait, MAX_ATTEMPT_WAIT)
        if reply is None:
            print(
                f"dp-fault: the fault manager did not answer within {args.timeout:g} s ({attempts} attempts)",
                file=sys.stderr,
            )
            return 3
    finally:
        session.close()
    print(f"success: {reply.success}")
    print(f"message: {reply.message}")
    print("healthy: " + ", ".join(f"{n}={'yes' if h else 'NO'}" for n, h in zip(reply.names, reply.healthy)))
    print(f"fully actuated: {reply.fully_actuated}")
    print(f"B-dagger ({len(reply.names)} x 3, rows thrusters, columns X, Y, N):")
    print(format_matrix(list(reply.b_pinv), list(reply.names)))
    return 0 if reply.success else 1


def _check_timeout(parser, timeout: float) -> None:
    if not (math.isfinite(timeout) and timeout > 0):
        parser.error(f"--timeout must be a positive number of seconds, got {timeout}")


def _namespace(parser, value: str) -> str:
    try:
        return ros.namespace_of(value)
    except ValueError as exc:
        parser.error(f"--namespace: {exc}")


def _domain() -> str:
    return os.environ.get("ROS_DOMAIN_ID", "0")


def setpoint_main(argv: list[str] | None = None) -> int:
    """``dp-setpoint N E PSI_DEG [--wait] [--namespace NS]``: send a set-point and wait for the controller.

    Without ``--wait`` it is published on ``dp/setpoint`` and the command ends at the controller's
    answer (taken, or refused with the reason). With ``--wait`` it is a ``dp/goto`` goal, and the
    command prints the goal's feedback with a progress bar until the vessel is there or ``--timeout``.
    """
    parser = argparse.ArgumentParser(
        prog="dp-setpoint",
        description="Send a position set-point to the controller (dp/setpoint; with --wait the dp/goto action).",
        epilog="exit codes: 0 taken (--wait: reached); 1 refused, not reached, or not answered in time; "
        "2 bad arguments; 3 no controller found",
    )
    parser.add_argument("n", type=float, help="north position (m)")
    parser.add_argument("e", type=float, help="east position (m)")
    parser.add_argument("psi_deg", type=float, help="heading (deg)")
    parser.add_argument(
        "--namespace", default="", metavar="NS", help="namespace of the graph (as given to dp-run --namespace)"
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=None,
        help="seconds to find the controller and get its answer (default 10); with --wait, to reach the "
        "set-point too (default 300)",
    )
    parser.add_argument(
        "--wait", action="store_true", help="send it as a dp/goto goal and follow it until reached (progress bar)"
    )
    parser.add_argument(
        "--position-tolerance",
        type=float,
        default=0.0,
        metavar="M",
        help="--wait: reached within M m (default: the controller's)",
    )
    parser.add_argument(
        "--heading-tolerance",
        type=float,
        default=0.0,
        metavar="DEG",
        help="--wait: and within DEG deg (default: the controller's)",
    )
    parser.add_argument(
        "--settle-time", type=float, default=0.0, metavar="S", help="--wait: held for S s (default: the controller's)"
    )
    args = parser.parse_args(argv)
    if not all(math.isfinite(v) for v in (args.n, args.e, args.psi_deg)):
        parser.error("N, E and PSI_DEG must be finite numbers")
    if args.timeout is None:
        args.timeout = 300.0 if args.wait else 10.0
    _check_timeout(parser, args.timeout)
    for flag in ("position_tolerance", "heading_tolerance", "settle_time"):
        value = getattr(args, flag)
        if not (math.isfinite(value) and value >= 0.0):
            parser.error(f"--{flag.replace('_', '-')} must be a number >= 0, got {value}")
    namespace = _namespace(parser, args.namespace)
    session = _Session("dp_setpoint", namespace)
    try:
        if args.wait:
            return wait_for_goal(session, args)
        return _send_setpoint(session, args)
    finally:
        session.close()


def _send_setpoint(session: _Session, args) -> int:
    """Publish on dp/setpoint until the controller answers (dp/controller/setpoint_result)."""
    deadline = time.monotonic() + args.timeout
    answers: list = []
    session.node.create_subscription(SetpointResult, ros.TOPIC_SETPOINT_RESULT, answers.append, ros.QOS_SETPOINT_RESULT)
    pub = session.node.create_publisher(PoseStamped, ros.TOPIC_SETPOINT, ros.QOS_LATCHED)
    msg = ros.pose_stamped((args.n, args.e, math.radians(args.psi_deg)), session.node.get_clock().now().to_msg())
    controller = ros.NODE_CONTROLLER
    if not session.wait(lambda: session.subscriber_matched(pub, ros.TOPIC_SETPOINT, controller), args.timeout):
        print(
            f"dp-setpoint: no {controller} subscribed to {session.node.resolve_topic_name(ros.TOPIC_SETPOINT)} "
            f"on {session.where()} within {args.timeout:g} s",
            file=sys.stderr,
        )
        return 3

    def answer():
        return next((a for a in answers if a.header.stamp == msg.header.stamp and a.source == "topic"), None)

    attempts, wait = 0, FIRST_ATTEMPT_WAIT
    while answer() is None and time.monotonic() < deadline:
        attempts += 1
        pub.publish(msg)  # the same message each time: a repeat is taken as the same set-point
        session.wait(lambda: answer() is not None, min(wait, max(0.0, deadline - time.monotonic())))
        wait = min(2 * wait, MAX_ATTEMPT_WAIT)
    reply = answer()
    if reply is None:
        print(
            f"dp-setpoint: the controller did not answer the set-point within {args.timeout:g} s ({attempts} attempts)",
            file=sys.stderr,
        )
        return 1
    if not reply.accepted:
        print(f"dp-setpoint: the controller refused the set-point: {reply.reason}", file=sys.stderr)
        return 1
    print(
        f"set-point n={args.n} m e={args.e} m psi={args.psi_deg} deg acknowledged by the controller"
        + (f" after {attempts} attempts" if attempts > 1 else "")
    )
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(fault_main())
