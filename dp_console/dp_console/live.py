"""The console on a running graph: :class:`LiveBackend`, a node of its own beside the DP nodes.

It subscribes as a viewer (volatile: joining replays no backlog) to the truth of
the simulator (``dp/sim/odom``, ``dp/sim/thruster_force``, ``dp/sim/thruster_failure``),
the controller's status and the allocation, the accommodated health, the detector when
there is one, and ``diagnostics`` (every non-OK entry becomes an alarm). The state is put
together on request from the latest message of each, under a lock, and cached per version.

Commands go the graph's own ways and come back with the graph's own answers:

- a move is a ``dp/goto`` goal; its answer is the controller's ``dp/controller/setpoint_result``
  for that goal (taken, or refused with the reason: the geofence), and its feedback and
  result fill the state's ``goal``;
- hold is a goal at the pose of the last odometry;
- a thruster out of service or back is the fault manager's ``set_thruster_fault`` service,
  whose ``message`` is the reason shown.

rclpy spins in a thread of its own; a command awaits, in the web server's event loop, a
future that the ROS callbacks complete from that thread.
"""

from __future__ import annotations

import asyncio
import logging
import math
import os
import threading
from collections import deque
from pathlib import Path

from dp_graph.domain import discovery_defaults

# DDS stays on loopback unless the caller says otherwise (before rclpy loads).
discovery_defaults(os.environ)

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from dp_console.alarms import AlarmStore  # noqa: E402
from dp_console.backend import (  # noqa: E402
    Backend,
    Outcome,
    environment_entry,
    eta_entry,
    finite_or_none,
    pose_entry,
    thruster_entry,
    vessel_entry,
)
from dp_core.config import DEFAULT_VEHICLE, load_vehicle  # noqa: E402
from dp_core.kinematics import wrap_angle  # noqa: E402
from dp_graph import ros  # noqa: E402
from dp_interfaces.action import GoTo  # noqa: E402
from dp_interfaces.msg import (  # noqa: E402
    AllocationStatus,
    ControllerStatus,
    FaultDetectorStatus,
    SetpointResult,
    ThrusterCommand,
    ThrusterHealth,
)
from dp_interfaces.srv import SetThrusterFault  # noqa: E402

LOG = logging.getLogger("dp_console")
#: How long a command waits for the graph's answer (s): the fault manager itself waits on the allocator.
ANSWER_TIMEOUT = 8.0
#: How long a command waits for the graph's action server or service to be discovered (s).
DISCOVERY_TIMEOUT = 5.0
#: One trail point per this many seconds of odometry.
TRAIL_PERIOD = 1.0


class LiveBackend(Backend):
    """The console's view of the graph in ``namespace`` (``""``: none), for the vessel of ``vehicle_file``."""

    mode = "live"

    def __init__(self, namespace: str = "", vehicle_file=None, scenario=None, trail_s: float = 300.0):
        self.namespace = ros.namespace_of(namespace)
        vehicle = scenario.vehicle if scenario is not None else load_vehicle(vehicle_file or DEFAULT_VEHICLE)
        thrusters = vehicle.thrusters
        self._names = list(thrusters.names)
        self._limits = {n: (float(lo), float(up)) for n, lo, up in zip(self._names, thrusters.L, thrusters.U)}
        self._azimuth = {t.name: t.azimuth for t in thrusters.thrusters}
        self._vessel = vessel_entry(
            getattr(scenario, "name", None) or Path(str(vehicle.source)).stem, [t.position for t in thrusters.thrusters]
        )
        self._environment = environment_entry(
            None if scenario is None else scenario.current, None if scenario is None else scenario.wind
        )
        self.alarms = AlarmStore()
        self._lock = threading.Lock()
        self._latest: dict[str, object] = {}
        self._trail: deque = deque(maxlen=max(2, int(trail_s / TRAIL_PERIOD) + 1))
        self._version = 0
        self._cache: tuple[int, dict] | None = None
        self._goal: dict | None = None
        self._goal_seq = 0
        self._answers: dict[tuple[int, int], SetpointResult] = {}
        self._closing = False

        self.context = Context()
        rclpy.init(context=self.context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node(
            f"dp_console_{os.getpid()}", namespace=self.namespace or None, context=self.context
        )
        subscriptions = {
            ros.TOPIC_SIM_ODOM: (Odometry, ros.QOS_VIEW),
            # What the controller sees (an observer's estimate at sea): the pose a hold holds.
            ros.TOPIC_NAV_ODOM: (Odometry, ros.QOS_VIEW),
            ros.TOPIC_CONTROLLER_STATUS: (ControllerStatus, ros.QOS_VIEW),
            ros.TOPIC_ALLOCATION: (AllocationStatus, ros.QOS_VIEW),
            ros.TOPIC_SIM_FORCE: (ThrusterCommand, ros.QOS_VIEW),
            ros.TOPIC_FDI_STATUS: (FaultDetectorStatus, ros.QOS_VIEW),
            ros.TOPIC_SIM_HEALTH: (ThrusterHealth, ros.QOS_LATCHED),
            ros.TOPIC_HEALTH: (ThrusterHealth, ros.QOS_LATCHED),
        }
        for topic, (msg_type, qos) in subscriptions.items():
            self.node.create_subscription(msg_type, topic, self._keeper(topic), qos)
        self.node.create_subscription(DiagnosticArray, ros.TOPIC_DIAGNOSTICS, self._on_diagnostics, ros.QOS_MONITOR)
        self.node.create_subscription(
            SetpointResult, ros.TOPIC_SETPOINT_RESULT, self._on_answer, ros.QOS_SETPOINT_RESULT
        )
        self._goto = ActionClient(self.node, GoTo, ros.ACTION_GOTO)
        self._fault = self.node.create_client(SetThrusterFault, ros.SRV_FAULT)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, name="dp_console_ros", daemon=True)
        self.thread.start()

    # ------------------------------------------------------------ ROS side (the executor's thread)

    def _spin(self) -> None:
        # A callback that raises must not end the spinning: the page would freeze on its last state
        # and every command would time out. Log it and go on, until the context shuts down.
        while self.context.ok() and not self._closing:
            try:
                self.executor.spin_once(timeout_sec=0.5)
            except rclpy.executors.ExternalShutdownException:
                return
            except Exception as exc:  # noqa: BLE001 - see above
                if self._closing or not self.context.ok():
                    return
                LOG.exception("dp-console: a ROS callback failed (%s); going on", type(exc).__name__)

    def _keeper(self, topic: str):
        def keep(msg) -> None:
            with self._lock:
                self._latest[topic] = msg
                if topic == ros.TOPIC_SIM_ODOM:
                    self._take_odometry(msg)
                self._version += 1

        return keep

    def _take_odometry(self, msg) -> None:
        t = ros.stamp_ns(msg.header.stamp) * 1e-9
        if not self._trail or t - self._trail[-1][0] >= TRAIL_PERIOD:
            p = msg.pose.pose.position
            self._trail.append((t, float(p.x), float(p.y)))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        t = ros.stamp_ns(msg.header.stamp) * 1e-9
        for status in msg.status:
            level = status.level if isinstance(status.level, int) else int.from_bytes(status.level, "little")
            self.alarms.update(status.name, level, status.message, t)
        with self._lock:
            self._version += 1

    def _on_answer(self, msg: SetpointResult) -> None:
        with self._lock:
            self._answers[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = msg
            if len(self._answers) > 100:
                self._answers.pop(next(iter(self._answers)))

    # ------------------------------------------------------------ the state

    def thruster_names(self) -> list[str]:
        return list(self._names)

    def version(self) -> int:
        with self._lock:
            return self._version + self.alarms.version

    def current_pose(self) -> tuple[float, float, float] | None:
        """The pose the controller works from (``dp/nav/odom``), else the simulator's."""
        with self._lock:
            odom = self._latest.get(ros.TOPIC_NAV_ODOM) or self._latest.get(ros.TOPIC_SIM_ODOM)
        return None if odom is None else ros.state_of(odom)[0]

    def state(self) -> dict:
        version = self.version()
        with self._lock:
            if self._cache is not None and self._cache[0] == version:
                return self._cache[1]
            latest = dict(self._latest)
            trail = [list(p) for p in self._trail]
            goal = None if self._goal is None else dict(self._goal)
        state = self._build(latest, trail, goal)
        with self._lock:
            self._cache = (version, state)
        return state

    def _build(self, latest: dict, trail: list, goal: dict | None) -> dict:
        odom = latest.get(ros.TOPIC_SIM_ODOM)
        status = latest.get(ros.TOPIC_CONTROLLER_STATUS)
        pose, t, wall_ms = None, None, None
        if odom is not None:
            eta, nu = ros.state_of(odom)
            pose = pose_entry(eta, nu)
            t = ros.stamp_ns(odom.header.stamp) * 1e-9
            wall_ms = ros.stamp_ns(odom.header.stamp) / 1e6
        return {
            "mode": self.mode,
            "namespace": self.namespace,
            "t": t,
            "stamp_wall_ms": wall_ms,
            "vessel": self._vessel,
            "pose": pose,
            "setpoint": None if status is None else eta_entry(status.eta_ref),
            "reference": None if status is None else eta_entry(status.eta_d),
            "trail": trail,
            "environment": self._environment,
            "thrusters": self._thrusters(latest),
            "allocation": self._allocation(latest.get(ros.TOPIC_ALLOCATION)),
            "detector": self._detector(latest.get(ros.TOPIC_FDI_STATUS)),
            "alarms": self.alarms.list(),
            "goal": goal,
        }

    def _thrusters(self, latest: dict) -> list[dict]:
        alloc = latest.get(ros.TOPIC_ALLOCATION)
        force = latest.get(ros.TOPIC_SIM_FORCE)
        physical = latest.get(ros.TOPIC_SIM_HEALTH)
        served = latest.get(ros.TOPIC_HEALTH)

        def by_name(msg, field: str) -> dict:
            return {} if msg is None else dict(zip(msg.names, list(getattr(msg, field, []) or [])))

        demand, output = by_name(alloc, "force"), by_name(force, "force")
        angle = by_name(force, "angle") or by_name(alloc, "angle")
        healthy, in_service = by_name(physical, "healthy"), by_name(served, "healthy") or by_name(alloc, "healthy")
        effectiveness = by_name(served, "effectiveness") or by_name(alloc, "effectiveness")
        out = []
        for name in self._names:
            lower, upper = self._limits[name]
            out.append(
                thruster_entry(
                    name,
                    demand=float(demand.get(name, math.nan)),
                    output=float(output.get(name, math.nan)),
                    lower=lower,
                    upper=upper,
                    angle=None if name not in angle else float(angle[name]),
                    azimuth=self._azimuth.get(name, False),
                    healthy=bool(healthy.get(name, True)),
                    in_service=bool(in_service.get(name, True)),
                    effectiveness=float(effectiveness.get(name, 1.0)),
                )
            )
        return out

    @staticmethod
    def _allocation(alloc) -> dict | None:
        if alloc is None:
            return None
        return {
            "alpha": finite_or_none(alloc.alpha),
            "method": alloc.method,
            "tau_uc": [finite_or_none(v) for v in ros.tau_of(alloc.tau_uc)],
            "tau_d": [finite_or_none(v) for v in ros.tau_of(alloc.tau_d)],
            "saturated": bool(alloc.saturated),
        }

    @staticmethod
    def _detector(msg) -> dict | None:
        if msg is None:
            return None
        return {"states": dict(zip(msg.names, msg.state)), "detections": int(msg.detections)}

    # ------------------------------------------------------------ commands (the web server's loop)

    async def goto(self, n: float, e: float, psi: float) -> Outcome:
        loop = asyncio.get_running_loop()
        # Discovery of the action server can lag the topics (just after start, on a loaded host).
        if await self._poll(loop, lambda: True if self._goto.server_is_ready() else None, DISCOVERY_TIMEOUT) is None:
            return Outcome(False, f"no controller serves {self.node.resolve_topic_name(ros.ACTION_GOTO)}")
        goal = GoTo.Goal(n=float(n), e=float(e), psi=float(psi))
        goal.header.frame_id = ros.WORLD_FRAME
        goal.header.stamp = self.node.get_clock().now().to_msg()
        key = (goal.header.stamp.sec, goal.header.stamp.nanosec)
        with self._lock:
            self._goal_seq += 1
            seq = self._goal_seq
            self._goal = {
                "status": "sent",
                "distance_m": None,
                "heading_error_deg": None,
                "elapsed_s": None,
                "reason": "",
                "target": eta_entry((n, e, psi)),
            }
            self._version += 1
        # Sent from the executor's thread (see ros.on_executor); the response's callback runs there too.
        sent = ros.on_executor(
            self.executor,
            lambda: self._goto.send_goal_async(goal, feedback_callback=lambda m: self._on_feedback(seq, m.feedback)),
        )
        sent.add_done_callback(lambda f: self._on_goal_response(seq, f))
        answer = await self._poll(loop, lambda: self._answers.get(key), ANSWER_TIMEOUT)
        if answer is None:
            self._set_goal(seq, status="unknown", reason="no answer from the controller yet")
            return Outcome(
                False,
                f"the controller did not answer within {ANSWER_TIMEOUT:g} s: the move may still be taken "
                "(watch the set-point)",
            )
        if not answer.accepted:
            self._set_goal(seq, status="refused", reason=answer.reason)
            return Outcome(False, answer.reason)
        return Outcome(True, f"moving to n={n:.2f} m e={e:.2f} m heading {math.degrees(psi):.1f} deg")

    async def hold(self) -> Outcome:
        pose = self.current_pose()
        if pose is None:
            return Outcome(False, "no odometry yet: the current pose is unknown")
        outcome = await self.goto(*pose)
        return Outcome(outcome.ok, "holding the current pose" if outcome.ok else outcome.reason)

    async def set_in_service(self, name: str, in_service: bool) -> Outcome:
        loop = asyncio.get_running_loop()
        if await self._poll(loop, lambda: True if self._fault.service_is_ready() else None, DISCOVERY_TIMEOUT) is None:
            return Outcome(False, f"no fault manager serves {self.node.resolve_service_name(ros.SRV_FAULT)}")
        request = SetThrusterFault.Request(thruster=name, failed=not in_service)
        future = self._fault.call_async(request)
        reply = await self._poll(loop, lambda: future.result() if future.done() else None, ANSWER_TIMEOUT)
        if reply is None:
            self._fault.remove_pending_request(future)
            return Outcome(False, f"the fault manager did not answer within {ANSWER_TIMEOUT:g} s")
        return Outcome(bool(reply.success), reply.message)

    @staticmethod
    async def _poll(loop, get, timeout: float):
        """``get()`` once it is not None, checked every 20 ms of the event loop; None after ``timeout`` s."""
        deadline = loop.time() + timeout
        while (value := get()) is None and loop.time() < deadline:
            await asyncio.sleep(0.02)
        return value

    # ------------------------------------------------------------ the goal (executor thread)

    def _set_goal(self, seq: int, **fields) -> None:
        with self._lock:
            if self._goal is not None and seq == self._goal_seq:
                self._goal.update(fields)
                self._version += 1

    def _on_feedback(self, seq: int, fb) -> None:
        self._set_goal(
            seq,
            status="active",
            distance_m=finite_or_none(fb.distance),
            heading_error_deg=finite_or_none(math.degrees(wrap_angle(fb.heading_error))),
            elapsed_s=finite_or_none(fb.elapsed),
        )

    def _on_goal_response(self, seq: int, future) -> None:
        handle = future.result()
        if handle is None or not handle.accepted:
            self._set_goal(seq, status="refused", reason="the controller did not accept the goal")
            return
        handle.get_result_async().add_done_callback(lambda f: self._on_result(seq, f))

    def _on_result(self, seq: int, future) -> None:
        response = future.result()
        result = response.result
        status = {4: "reached", 5: "canceled", 6: "aborted"}.get(response.status, "aborted")
        if not result.reached and status == "reached":
            status = "aborted"
        with self._lock:
            refused = self._goal is not None and seq == self._goal_seq and self._goal.get("status") == "refused"
        self._set_goal(
            seq,
            status="refused" if refused else status,
            reason=result.reason,
            distance_m=finite_or_none(result.distance),
            heading_error_deg=finite_or_none(math.degrees(result.heading_error)),
            elapsed_s=finite_or_none(result.elapsed),
        )

    def close(self) -> None:
        self._closing = True
        self.executor.shutdown(timeout_sec=1.0)
        self.thread.join(timeout=5.0)
        self.node.destroy_node()
        if self.context.ok():
            rclpy.shutdown(context=self.context)
