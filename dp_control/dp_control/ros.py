"""Shared plumbing of the nodes: environment, QoS, parameters, conversions, main()."""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

# DDS must stay on loopback (shared/NOTES.md); our entry points default to it
# before rclpy is imported, and a caller may still override it explicitly.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy  # noqa: E402
from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Wrench  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor  # noqa: E402
from rclpy.exceptions import InvalidParameterValueException, ParameterException  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from dp_core.config import DEFAULT_CONTROLLER, DEFAULT_VEHICLE  # noqa: E402
from dp_core.errors import InputError  # noqa: E402
from dp_core.kinematics import quaternion_of_yaw, yaw_of_quaternion  # noqa: E402

WORLD_FRAME = "ned"
BODY_FRAME = "base_link"

def reliable_qos(depth: int, transient_local: bool) -> QoSProfile:
    """A reliable keep-last profile; transient-local gives late joiners the last ``depth`` messages."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE,
    )


#: Per-step topics: reliable, transient-local (a reader matched a moment late
#: still gets the first steps). Keep-last on the writer side is what bounds a
#: slow reader's backlog before samples are overwritten: 1000 steps leaves the
#: recorder seconds of slack where the critical path needs only a few.
QOS_STEP = reliable_qos(1000, transient_local=True)
#: State topics (health, set-point acknowledgements): the last value reaches late joiners.
QOS_LATCHED = reliable_qos(1, transient_local=True)
#: Incoming set-points: volatile, so that any reliable publisher (transient-local
#: or not) matches; senders wait for the acknowledgement on /dp/controller/setpoint.
QOS_SETPOINT_IN = reliable_qos(10, transient_local=False)

# Topic and service names: a contract that outside checks rely on.
TOPIC_SIM_ODOM = "/dp/sim/odom"
TOPIC_SIM_FORCE = "/dp/sim/thruster_force"
TOPIC_SIM_HEALTH = "/dp/sim/thruster_failure"
TOPIC_NAV_ODOM = "/dp/nav/odom"
TOPIC_SETPOINT = "/dp/setpoint"
TOPIC_SETPOINT_ACTIVE = "/dp/controller/setpoint"
TOPIC_CONTROLLER_STATUS = "/dp/controller/status"
TOPIC_TAU_UC = "/dp/tau_uc"
TOPIC_TAU_D = "/dp/tau_d"
TOPIC_THRUSTER_CMD = "/dp/thruster_cmd"
TOPIC_ALLOCATION = "/dp/allocation"
TOPIC_HEALTH = "/dp/thruster_health"
TOPIC_FDI_STATUS = "/dp/fault_detector/status"
SRV_FAULT = "/dp/fault_manager/set_thruster_fault"
SRV_SIM_FAILURE = "/dp/sim/set_thruster_failure"
SRV_RUN_UNTIL = "/dp/sim/run_until"
SRV_ALLOCATOR_CONFIG = "/dp/allocator/set_config"


class ParameterRangeError(ValueError):
    """A parameter given at start lies outside its declared range."""


# ---------------------------------------------------------------- parameters

def declare(node, name: str, default, description: str, *, low=None, high=None, read_only: bool = True):
    """Declare a parameter with a descriptor (description, range, read-only) and return its value.

    Raises :class:`ParameterRangeError` naming the parameter and its range when
    an override lies outside it; :func:`main` turns that into exit code 2.
    """
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    if low is not None or high is not None:
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            raise TypeError(f"a range needs a numeric parameter: {name}")
        if isinstance(default, int):
            descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=0)]
        else:
            descriptor.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
    try:
        value = node.declare_parameter(name, default, descriptor).value
    except (InvalidParameterValueException, ParameterException) as exc:
        raise ParameterRangeError(f"parameter '{name}' of node '{node.get_name()}': {exc}") from None
    if low is not None and not (low <= value <= high):
        # rclpy enforces ranges on set_parameters, and on overrides at declare time
        # in recent releases; this keeps the contract whatever the release does.
        raise ParameterRangeError(f"parameter '{name}' of node '{node.get_name()}' = {value} is outside [{low}, {high}]")
    return value


def declare_double_array(node, name: str, description: str) -> list[float] | None:
    """Declare a read-only double-array parameter without a default; None unless it was given."""
    from rclpy.parameter import Parameter

    descriptor = ParameterDescriptor(description=description, read_only=True)
    try:
        value = node.declare_parameter(name, Parameter.Type.DOUBLE_ARRAY, descriptor).value
    except (InvalidParameterValueException, ParameterException) as exc:
        raise ParameterRangeError(f"parameter '{name}' of node '{node.get_name()}': {exc}") from None
    return None if value is None else [float(v) for v in value]


def declare_common(node, *, vehicle: bool = True, rate: bool = True, lockstep: bool = True) -> dict:
    """The parameters most nodes share: config files, control rate, lock-step mode."""
    out = {}
    if vehicle:
        out["vehicle_file"] = declare(node, "vehicle_file", str(DEFAULT_VEHICLE), "vehicle YAML (model, thrusters, allocation weights)")
    if rate:
        out["control_rate"] = declare(node, "control_rate", 20.0, "control step rate (Hz); t_k = k / control_rate", low=0.1, high=1000.0)
    if lockstep:
        out["lockstep"] = declare(node, "lockstep", True, "true: the simulator owns time and steps wait for each other; false: wall-clock timers")
    return out


def controller_file_parameter(node) -> str:
    return declare(node, "controller_file", str(DEFAULT_CONTROLLER), "controller YAML (Table 1 gains, or auto: true)")


# ---------------------------------------------------------------- time

def stamp_ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def to_stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def step_stamp(k: int, rate: float) -> Time:
    """The stamp of control step ``k``, ``t_k = k / rate``, to the nanosecond."""
    return to_stamp(round(k * 1e9 / rate))


def step_of(stamp: Time, rate: float) -> int:
    """The control step a stamp belongs to (the inverse of :func:`step_stamp`)."""
    return round(stamp_ns(stamp) * rate / 1e9)


# ---------------------------------------------------------------- conversions

#: Quaternion <-> heading, shared with the reference simulation (see as_transmitted).
yaw_to_quaternion = quaternion_of_yaw
quaternion_to_yaw = yaw_of_quaternion


def odometry(eta, nu, stamp: Time) -> Odometry:
    """``nav_msgs/Odometry`` of the state: position n, e; yaw about z (down); body u, v, r."""
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = BODY_FRAME
    msg.pose.pose.position.x = float(eta[0])
    msg.pose.pose.position.y = float(eta[1])
    q = msg.pose.pose.orientation
    q.x, q.y, q.z, q.w = yaw_to_quaternion(float(eta[2]))
    msg.twist.twist.linear.x = float(nu[0])
    msg.twist.twist.linear.y = float(nu[1])
    msg.twist.twist.angular.z = float(nu[2])
    return msg


def state_of(msg: Odometry) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """``(eta, nu)`` of an Odometry; raises InputError for NaN/inf or a bad quaternion."""
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    t = msg.twist.twist
    values = (p.x, p.y, t.linear.x, t.linear.y, t.angular.z)
    if not all(math.isfinite(v) for v in values):
        raise InputError("odometry has a non-finite position or velocity")
    psi = quaternion_to_yaw(q.x, q.y, q.z, q.w)
    return (p.x, p.y, psi), (t.linear.x, t.linear.y, t.angular.z)


def eta_of_pose(pose) -> tuple[float, float, float]:
    """``eta_ref`` of a Pose (n, e, yaw); raises InputError for NaN/inf or a bad quaternion."""
    p = pose.position
    q = pose.orientation
    if not (math.isfinite(p.x) and math.isfinite(p.y)):
        raise InputError("set-point position is not finite")
    return p.x, p.y, quaternion_to_yaw(q.x, q.y, q.z, q.w)


def wrench(tau) -> Wrench:
    """``geometry_msgs/Wrench`` of ``tau = (X, Y, N)``: force.x, force.y, torque.z."""
    msg = Wrench()
    msg.force.x = float(tau[0])
    msg.force.y = float(tau[1])
    msg.torque.z = float(tau[2])
    return msg


def tau_of(msg: Wrench) -> tuple[float, float, float]:
    """``(X, Y, N)`` of a Wrench; raises InputError if any component is non-finite."""
    values = (msg.force.x, msg.force.y, msg.force.z, msg.torque.x, msg.torque.y, msg.torque.z)
    if not all(math.isfinite(v) for v in values):
        raise InputError("wrench has a non-finite component")
    return msg.force.x, msg.force.y, msg.torque.z


# ---------------------------------------------------------------- bad input

@dataclass
class Rejections:
    """Counts dropped inputs and warns, throttled, naming the latest reason."""

    node: object
    count: int = 0

    def reject(self, what: str, reason: object) -> None:
        self.count += 1
        self.node.get_logger().warning(
            f"dropped {what}: {reason} ({self.count} dropped so far); keeping the last safe command",
            throttle_duration_sec=2.0,
        )


# ---------------------------------------------------------------- main

#: How a node's process waits for work. ``events``: rclpy's EventsExecutor,
#: driven by ``spin_once`` (its ``spin()`` busy-loops and delivers nothing in
#: rclpy 7.1.6, and it cannot run ``async def`` service callbacks); several
#: times cheaper per wake-up than ``single``, the SingleThreadedExecutor, which
#: rebuilds its wait set in Python every time (bench/README.md).
LOOPS = ("single", "events")


def executor_for(loop: str):
    """A fresh executor for ``loop`` (see LOOPS)."""
    if loop == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if loop == "single":
        return rclpy.executors.SingleThreadedExecutor()
    raise ValueError(f"executor loop must be one of {', '.join(LOOPS)}, got {loop!r}")


def spin(executor, loop: str) -> None:
    """Process work until the context shuts down (Ctrl-C, SIGTERM)."""
    if loop == "events":
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.5)
    else:
        executor.spin()


def main(node_factory: Callable[[], object], argv: list[str] | None = None, *,
         loop: str = "single", coroutines: bool = False) -> int:
    """Run one node until Ctrl-C or SIGTERM; exit 2 on a bad parameter or config at start.

    ``loop`` is the node's executor loop; ``DP_EXECUTOR`` overrides it, except
    for nodes with ``async def`` service callbacks (``coroutines``), which only
    the SingleThreadedExecutor runs. rclpy's own signal handlers are kept:
    they wake the executor's wait, which a plain Python handler cannot do while
    rcl_wait blocks.
    """
    argv = sys.argv if argv is None else argv
    if not coroutines:
        loop = os.environ.get("DP_EXECUTOR", loop)
    if loop not in LOOPS:
        print(f"DP_EXECUTOR must be one of {', '.join(LOOPS)}, got {loop!r}", file=sys.stderr)
        return 2
    rclpy.init(args=argv)
    node = None
    try:
        try:
            node = node_factory()
        except (ParameterRangeError, ValueError, OSError) as exc:
            print(f"{Path(argv[0]).name}: {exc}", file=sys.stderr, flush=True)
            return 2
        executor = executor_for(loop)
        executor.add_node(node)
        try:
            spin(executor, loop)
        except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
            pass
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
