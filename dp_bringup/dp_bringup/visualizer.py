"""``visualizer`` node: ``visualization`` (visualization_msgs/MarkerArray) in the world frame ``ned``.

What Foxglove's 3D panel and RViz show, live or from the bag: the hull
outline at the vessel's pose, one thrust arrow per thruster (length = force /
limit, green; orange at its limit or while alpha < 1; red when out of the
allocation or physically failed), the set-point pose, the current as an
arrow, a short trail, and a text with alpha and the time.

Subscribes ``dp/sim/odom``, ``dp/allocation``, ``dp/controller/setpoint`` and
``dp/sim/thruster_failure`` (volatile views: joining replays no backlog);
publishes at ``rate`` Hz of the wall clock. ``dp-run`` starts it in real
time (``--viz-rate``, 5 Hz by default) and not in lock-step, where it would
only add load to the graph. Markers are in ``ned`` (x north, y east, z down):
in a z-up viewer the picture is seen from below; the README says how to view
it from above.
"""

from __future__ import annotations

import math
import sys
from collections import deque

from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from visualization_msgs.msg import Marker, MarkerArray

from dp_core import inputs
from dp_core.config import load_vehicle
from dp_core.errors import InputError
from dp_core.geometry import body_to_world, hull_outline, limit_of, thrust_arrows
from dp_graph import ros
from dp_interfaces.msg import AllocationStatus, ThrusterHealth

GREEN = (0.10, 0.65, 0.25)
ORANGE = (0.95, 0.55, 0.05)
RED = (0.85, 0.10, 0.10)
GREY = (0.45, 0.45, 0.45)
BLUE = (0.10, 0.35, 0.85)
#: Arrow length at a thruster's limit, and per m/s of current (m).
ARROW_AT_LIMIT = 1.0
CURRENT_ARROW_PER_MPS = 2.0


def thrust_colour(force: float, lower: float, upper: float, healthy: bool, alpha: float) -> tuple[float, float, float]:
    """Red out of the allocation / failed, orange at the limit or while alpha < 1, else green."""
    if not healthy:
        return RED
    if alpha < 1.0 or abs(force) >= 0.999 * limit_of(force, lower, upper):
        return ORANGE
    return GREEN


class VisualizerNode(Node):
    def __init__(self, **kwargs):
        super().__init__(ros.NODE_VISUALIZER, **kwargs)
        common = ros.declare_common(self, rate=False, lockstep=False)
        self.rate = ros.declare(
            self, "rate", 5.0, "markers published per second (wall clock); 0: none", low=0.0, high=100.0
        )
        self.trail_seconds = ros.declare(
            self, "trail_seconds", 30.0, "length of the trail (s of markers)", low=0.0, high=3600.0
        )
        speed = ros.declare(self, "current.speed", 0.0, "current speed V_c drawn as an arrow (m/s)", low=0.0, high=20.0)
        direction = ros.declare(
            self, "current.direction_deg", 0.0, "NED direction the current flows toward (deg)", low=-360.0, high=360.0
        )
        self.current = (speed, math.radians(direction))
        thrusters = load_vehicle(common["vehicle_file"]).thrusters
        self.names = list(thrusters.names)
        self.positions = [t.position for t in thrusters.thrusters]
        self.directions = [t.direction for t in thrusters.thrusters]
        self.L = thrusters.L.tolist()
        self.U = thrusters.U.tolist()
        self.hull = hull_outline(self.positions)
        self.eta = None
        self.setpoint = None
        self.allocation: AllocationStatus | None = None
        self.physically_failed = [False] * len(self.names)
        self.trail: deque = deque(maxlen=max(2, int(self.trail_seconds * max(self.rate, 0.1))))
        self.pub = self.create_publisher(MarkerArray, ros.TOPIC_VISUALIZATION, ros.QOS_MONITOR)
        self.create_subscription(Odometry, ros.TOPIC_SIM_ODOM, self._on_odom, ros.QOS_VIEW)
        self.create_subscription(AllocationStatus, ros.TOPIC_ALLOCATION, self._on_allocation, ros.QOS_VIEW)
        self.create_subscription(PoseStamped, ros.TOPIC_SETPOINT_ACTIVE, self._on_setpoint, ros.QOS_LATCHED)
        self.create_subscription(ThrusterHealth, ros.TOPIC_SIM_HEALTH, self._on_health, ros.QOS_LATCHED)
        if self.rate > 0:
            self.create_timer(1.0 / self.rate, self._publish)

    def _on_odom(self, msg: Odometry) -> None:
        try:
            self.eta, _ = ros.state_of(msg)
        except InputError:
            pass  # keep the last good pose; the controller counts bad odometry

    def _on_allocation(self, msg: AllocationStatus) -> None:
        try:
            # The markers index these per thruster: another length would end the node (fuzzing found).
            inputs.check_per_thruster("allocation", len(self.names), force=list(msg.force), healthy=list(msg.healthy))
            inputs.check_finite("allocation", [msg.alpha])
        except InputError:
            return  # keep the last valid allocation; the allocator's own status is what monitors read
        self.allocation = msg

    def _on_setpoint(self, msg: PoseStamped) -> None:
        try:
            self.setpoint = ros.eta_of_pose(msg.pose)
        except InputError:
            pass

    def _on_health(self, msg: ThrusterHealth) -> None:
        mask = dict(zip(msg.names, msg.healthy))
        self.physically_failed = [not mask.get(n, True) for n in self.names]

    # ------------------------------------------------------------ markers

    def _publish(self) -> None:
        if self.eta is None:
            return
        self.trail.append((self.eta[0], self.eta[1]))
        self.pub.publish(self.markers(self.get_clock().now().to_msg()))

    def markers(self, stamp) -> MarkerArray:
        out = MarkerArray()
        eta = self.eta
        alloc = self.allocation
        forces = list(alloc.force) if alloc is not None else [0.0] * len(self.names)
        healthy = list(alloc.healthy) if alloc is not None else [True] * len(self.names)
        alpha = float(alloc.alpha) if alloc is not None else 1.0

        def marker(ns: str, mid: int, kind: int, colour, width: float = 0.05) -> Marker:
            m = Marker()
            m.header.stamp = stamp
            m.header.frame_id = ros.WORLD_FRAME
            m.ns, m.id, m.type, m.action = ns, mid, kind, Marker.ADD
            m.pose.orientation.w = 1.0
            m.scale.x = width
            m.color.r, m.color.g, m.color.b = colour
            m.color.a = 1.0
            out.markers.append(m)
            return m

        hull = marker("hull", 0, Marker.LINE_STRIP, BLUE, 0.04)
        hull.points = [Point(x=float(n), y=float(e)) for n, e in body_to_world(self.hull, eta)]
        limits = [limit_of(f, lo, up) for f, lo, up in zip(forces, self.L, self.U)]
        arrows = thrust_arrows(self.positions, self.directions, forces, limits, eta, ARROW_AT_LIMIT)
        for i, (start, end) in enumerate(arrows):
            ok = healthy[i] and not self.physically_failed[i]
            arrow = marker("thrust", i, Marker.ARROW, thrust_colour(forces[i], self.L[i], self.U[i], ok, alpha), 0.05)
            arrow.scale.y, arrow.scale.z = 0.12, 0.15
            arrow.points = [Point(x=float(start[0]), y=float(start[1])), Point(x=float(end[0]), y=float(end[1]))]
        if self.setpoint is not None:
            sp = marker("setpoint", 0, Marker.ARROW, (0.55, 0.15, 0.75), 1.0)
            sp.scale.y = sp.scale.z = 0.15
            sp.pose.position.x, sp.pose.position.y = float(self.setpoint[0]), float(self.setpoint[1])
            q = sp.pose.orientation
            q.x, q.y, q.z, q.w = ros.yaw_to_quaternion(self.setpoint[2])
        speed, direction = self.current
        if speed > 0:
            cur = marker("current", 0, Marker.ARROW, (0.0, 0.6, 0.8), 0.06)
            cur.scale.y, cur.scale.z = 0.15, 0.2
            base = (eta[0] - 3.0, eta[1] - 3.0)
            tip = (
                base[0] + CURRENT_ARROW_PER_MPS * speed * math.cos(direction),
                base[1] + CURRENT_ARROW_PER_MPS * speed * math.sin(direction),
            )
            cur.points = [Point(x=base[0], y=base[1]), Point(x=tip[0], y=tip[1])]
        if len(self.trail) > 1:
            trail = marker("trail", 0, Marker.LINE_STRIP, GREY, 0.03)
            trail.points = [Point(x=float(n), y=float(e)) for n, e in self.trail]
        text = marker("label", 0, Marker.TEXT_VIEW_FACING, (0.1, 0.1, 0.1), 0.3)
        text.scale.z = 0.3
        text.pose.position.x, text.pose.position.y, text.pose.position.z = float(eta[0]), float(eta[1]), -1.5
        text.text = f"alpha = {alpha:.3f}"
        return out


def main(argv=None) -> int:
    return ros.main(VisualizerNode, argv, loop="events")


if __name__ == "__main__":
    sys.exit(main())
