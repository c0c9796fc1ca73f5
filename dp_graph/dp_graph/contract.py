"""The graph's contract beside its names: QoS profiles, time stamps and message conversions.

The names themselves (nodes, topics, services, types, connections) are in
:mod:`dp_graph.names`, which needs no ROS.
"""

from __future__ import annotations

import math
import os
import struct

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Wrench
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from dp_core.errors import InputError
from dp_core.kinematics import quaternion_of_yaw, yaw_of_quaternion
from dp_core.timing import step_of_ns, step_time_ns
from dp_graph.names import BODY_FRAME, WORLD_FRAME

# ---------------------------------------------------------------- QoS


def reliable_qos(depth: int, transient_local: bool) -> QoSProfile:
    """A reliable keep-last profile; transient-local gives late joiners the last ``depth`` messages."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE,
    )


#: Per-step topics: reliable, transient-local (a reader matched a moment late
#: still gets the first steps). Keep-last on the writer side is what bounds a
#: slow reader's backlog before samples are overwritten: 1000 steps leaves the
#: recorder seconds of slack where the critical path needs only a few.
QOS_STEP = reliable_qos(1000, transient_local=True)
#: State topics (health, set-point acknowledgements): the last value reaches late joiners.
QOS_LATCHED = reliable_qos(1, transient_local=True)
#: The controller's answers to set-points: a few kept for late joiners, so that a sender that sent
#: two in a row still finds its own.
QOS_SETPOINT_RESULT = reliable_qos(10, transient_local=True)
#: Incoming set-points: volatile, so that any reliable publisher (transient-local
#: or not) matches; senders wait for the acknowledgement on dp/controller/setpoint.
QOS_SETPOINT_IN = reliable_qos(10, transient_local=False)
#: Diagnostics and markers: reliable, volatile, shallow (as ROS tools publish them).
QOS_MONITOR = reliable_qos(10, transient_local=False)
#: Live viewers (dp-status, the visualizer) of per-step topics: volatile so that
#: joining does not replay a backlog; matches the transient-local writers.
QOS_VIEW = reliable_qos(20, transient_local=False)
#: The control nodes' per-step inputs in real time: volatile. Nothing there needs
#: history (the graph is matched before the first step), and a node restarted by
#: ``dp-run --respawn`` would otherwise be handed up to 1000 stale messages per
#: topic, all sent, decoded and skipped before the first fresh one: measured,
#: up to 1.5 s of its way back on a loaded 2-core host.
QOS_STEP_LIVE = reliable_qos(QOS_STEP.depth, transient_local=False)


#: The control path's per-step inputs in real time: the simulator's odometry at
#: navigation, the navigated odometry and tau_d at the controller, tau_uc at the
#: allocator, the thruster commands at the drives. Best effort, keep-last 100,
#: volatile: a lost sample is not worth re-sending, the next one is fresher. A reliable reader
#: delivers in order, so one sample lost on a congested link holds every later
#: one until its retransmission arrives (head-of-line blocking), and the
#: retransmissions of stale samples crowd the link further: measured, a tbf
#: rate limit at half the traffic left every drive at 0 N for a whole 16 s run.
#: A best-effort reader takes the next fresh sample instead, and the stamps'
#: staleness checks (allocator watchdog, drive command timeout) decide what is
#: too old. The writers stay reliable: the recorder's readers still get every
#: sample the link can carry, and a reliable writer matches best-effort readers.
#: Depth 100, not 1: samples that arrive together (a burst, or a late executor)
#: are each judged by the node, so every rejected one is counted, and the node's
#: own freshness checks, not the middleware, decide which are too old. 10 was
#: too few: a 40-message burst at 200 Hz (the fuzz test) overran it once on a
#: loaded host, and one bad sample went uncounted. 100 is 5 s at 20 Hz.
QOS_CONTROL_LIVE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)


def step_input_qos(lockstep: bool) -> QoSProfile:
    """What a monitoring node (the fault detector) subscribes a per-step topic with: QOS_STEP in lock-step, QOS_STEP_LIVE in real time."""
    return QOS_STEP if lockstep else QOS_STEP_LIVE


#: ``DP_CONTROL_QOS=reliable`` in a node's environment gives its real-time control-path readers
#: QOS_STEP_LIVE instead (reliable, in order): only to measure what best effort buys (make bench).
CONTROL_QOS_ENV = "DP_CONTROL_QOS"


def control_input_qos(lockstep: bool) -> QoSProfile:
    """What a control-path node subscribes its per-step input with: QOS_STEP in lock-step (every step, in order), QOS_CONTROL_LIVE in real time."""
    if lockstep:
        return QOS_STEP
    choice = os.environ.get(CONTROL_QOS_ENV, "best_effort")
    if choice not in ("best_effort", "reliable"):
        raise ValueError(f"{CONTROL_QOS_ENV}={choice!r}: must be 'best_effort' (the default) or 'reliable'")
    return QOS_STEP_LIVE if choice == "reliable" else QOS_CONTROL_LIVE


# ---------------------------------------------------------------- time


def stamp_ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def raw_stamp_ns(data: bytes) -> int | None:
    """The stamp of a serialized message that begins with a ``Time`` (a ``std_msgs/Header``, or ``rosgraph_msgs/Clock``).

    Reads only the first 8 bytes after the CDR encapsulation header, so a node that
    forwards or records messages undecoded still knows their time. None for a
    message too short to hold one, or a nanosecond field out of range.
    """
    if len(data) < 12:
        return None
    sec, nanosec = struct.unpack_from("<iI" if data[1] & 1 else ">iI", data, 4)
    return sec * 1_000_000_000 + nanosec if nanosec < 1_000_000_000 else None


def to_stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def step_stamp(k: int, rate: float) -> Time:
    """The stamp of control step ``k``, ``t_k = k / rate``, to the nanosecond."""
    return to_stamp(step_time_ns(k, rate))


def step_of(stamp: Time, rate: float) -> int:
    """The control step a stamp belongs to (:func:`dp_core.timing.step_of_ns`, the scenario's rule too)."""
    return step_of_ns(stamp_ns(stamp), rate)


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


def pose_stamped(eta, stamp: Time):
    """``geometry_msgs/PoseStamped`` of a set-point ``eta_ref = (n, e, psi)`` in the world frame."""
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    msg.pose.position.x = float(eta[0])
    msg.pose.position.y = float(eta[1])
    q = msg.pose.orientation
    q.x, q.y, q.z, q.w = yaw_to_quaternion(float(eta[2]))
    return msg


#: Covariance of what a sensor does not measure (a position reference's heading, a heading
#: reference's position): "very large", as REP 103 practice has it for unmeasured entries.
UNMEASURED_VARIANCE = 1.0e12


def sensor_pose(reading, stamp: Time):
    """``geometry_msgs/PoseWithCovarianceStamped`` of a sensor reading (:class:`dp_core.sensors.Reading`).

    A position reference fills x, y (n, e) and their variances; a heading
    reference the yaw (quaternion) and its variance; the rest of the diagonal
    is :data:`UNMEASURED_VARIANCE`. The frame is the world frame.
    """
    from geometry_msgs.msg import PoseWithCovarianceStamped

    msg = PoseWithCovarianceStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    cov = [0.0] * 36
    for i in (0, 7, 14, 21, 28, 35):
        cov[i] = UNMEASURED_VARIANCE
    q = msg.pose.pose.orientation
    if reading.kind == "position":
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(reading.value[0]), float(reading.value[1])
        cov[0] = cov[7] = float(reading.variance)
        q.w = 1.0
    else:
        q.x, q.y, q.z, q.w = yaw_to_quaternion(float(reading.value[0]))
        cov[35] = float(reading.variance)
    msg.pose.covariance = cov
    return msg


def reading_of(msg, sensor: str, kind: str, taken: int):
    """The :class:`dp_core.sensors.Reading` a sensor message carries; InputError for NaN or a bad quaternion."""
    from dp_core.sensors import Reading

    p = msg.pose.pose.position
    cov = msg.pose.covariance
    if kind == "position":
        value = (float(p.x), float(p.y))
        variance = float(cov[0])
    else:
        q = msg.pose.pose.orientation
        value = (quaternion_to_yaw(q.x, q.y, q.z, q.w),)
        variance = float(cov[35])
    if not all(math.isfinite(v) for v in value) or not (math.isfinite(variance) and variance > 0.0):
        raise InputError(f"sensor {sensor}: a non-finite value or a variance that is not > 0")
    return Reading(sensor, kind, taken, value, variance)


def wrench(tau) -> Wrench:
    """``geometry_msgs/Wrench`` of ``tau = (X, Y, N)``: force.x, force.y, torque.z."""
    msg = Wrench()
    msg.force.x = float(tau[0])
    msg.force.y = float(tau[1])
    msg.torque.z = float(tau[2])
    return msg


def wrench_stamped(tau, stamp: Time, frame: str = BODY_FRAME):
    """``geometry_msgs/WrenchStamped`` of ``tau = (X, Y, N)`` in ``frame``."""
    from geometry_msgs.msg import WrenchStamped

    msg = WrenchStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    msg.wrench = wrench(tau)
    return msg


def tau_of(msg: Wrench) -> tuple[float, float, float]:
    """``(X, Y, N)`` of a Wrench; raises InputError if any component is non-finite."""
    values = (msg.force.x, msg.force.y, msg.force.z, msg.torque.x, msg.torque.y, msg.torque.z)
    if not all(math.isfinite(v) for v in values):
        raise InputError("wrench has a non-finite component")
    return msg.force.x, msg.force.y, msg.torque.z
