"""``vehicle_sim`` node: the vehicle (1)/(5) in a current (and wind), driven by ``/dp/thruster_cmd``.

Publishes ``dp/sim/odom`` (ground truth) and ``dp/sim/thruster_force`` (the
forces that acted: clipped to the limits, 0 N for a physically failed
thruster), and ``diagnostics``. Serves ``dp/sim/set_thruster_failure``
(physical fault injection, separate from accommodation) and
``dp/sim/run_until``. Names are relative: resolved in the node's namespace.
At sea (``waves.*``) it adds the waves' drift to the plant and publishes
``dp/sim/wave_motion`` and ``dp/sim/wave_drift``; with ``sensors.publish`` it
publishes the vessel file's sensors (:mod:`dp_sim.sea`).

``/dp/sim/thruster_force`` is a sensor: the forces that acted plus seeded
Gaussian noise (``feedback.*``; NaN when the vehicle has no feedback); the
physics use the true forces. A fault has a kind: failed (0 N), stuck (a held
force) or degraded (a fraction of the clipped command).

Lock-step (default): the simulator owns time and publishes ``/clock``. Step
``k`` completes only when the command stamped ``t_k`` has arrived; the plant
then integrates over ``[t_k, t_{k+1})`` and the state at ``t_{k+1}`` goes out.
``run_until`` lets a script stop the clock at a step to apply events there.
With ``detector_gate`` the state of ``t_k`` goes out only once the fault
detector's status of step ``k - detector_delay`` has arrived: whatever it
confirmed on those data has then reached the allocator, so it acts at a step
fixed by the data (the detector's path is shorter than the loop's, so this
costs no step).
Real time: a wall-clock timer at ``control_rate`` integrates with the latest
command held (zero-order hold), as a thruster drive does, but only while it is
fresh: when the last valid command arrived more than ``command_timeout`` s ago
(steady clock, arrival time: stamps from another host may be skewed) the
thrusters are commanded 0 N, as a drive's own communication watchdog does,
until the next valid command arrives. This is the drive side's guard, apart
from the allocator's watchdog (which guards ``/dp/tau_uc`` and cannot act
when the allocator itself or the link to the drives fails). With ``autostart: false`` (what ``dp-run``
sets) the timer starts only when ``run_until`` asks for a step, and stops
there: a run of ``duration`` lasts exactly ``duration * control_rate`` steps.
"""

from __future__ import annotations

import math
import sys

from nav_msgs.msg import Odometry
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock

from dp_core import inputs
from dp_core.errors import ConfigError, InputError, UnderactuatedError
from dp_core.plant import Plant, ThrusterFault
from dp_graph import diagnostics, ros
from dp_interfaces.msg import FaultDetectorStatus, ThrusterCommand, ThrusterHealth
from dp_interfaces.srv import RunUntil, SetThrusterFault
from dp_sim.parameters import declare_parameters
from dp_sim.sea import SeaPublisher

#: Real time: the longest the first step waits for the state's subscribers to be matched (s).
START_MATCH_GRACE_S = 2.0


class VehicleSimNode(ros.WithoutDefaultEventHandlers, Node):
    def __init__(self, **kwargs):
        super().__init__("vehicle_sim", **kwargs)
        params = declare_parameters(self)
        vehicle = params.vehicle
        self.rate = params.control_rate
        self.lockstep = params.lockstep
        self.substeps = params.substeps
        self.duration = params.duration
        self.autostart = params.autostart
        self.gate = params.detector_gate
        self.gate_delay = params.detector_delay
        self.gate_timeout = params.detector_timeout
        self.command_timeout = params.command_timeout
        self.names = list(vehicle.thrusters.names)
        self.thrusters = vehicle.thrusters
        self.configurations = vehicle.configurations()  # only to tell whether the working set is fully actuated
        self.plant = Plant(
            vehicle.model, vehicle.thrusters, params.current, params.eta0, feedback=params.feedback, wind=params.wind
        )
        self._fdi_done = -1  # highest step whose detector status arrived
        self._gate_since: int | None = None  # steady ns since which the gate holds the clock
        self.steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self.dt = 1.0 / self.rate
        self.final_step = round(self.duration * self.rate) if self.duration > 0.0 else None
        self.rejections = ros.Rejections(self)

        self.k = 0  # the plant is at t_k
        self._published = False  # odometry of t_k is out
        self._limit: int | None = None  # lock-step: pause when reaching this step
        self._waiters: list[tuple[int, Future]] = []
        self._held = (0.0,) * len(self.names)  # real time: the command held
        self._held_angle: tuple | None = None  # its azimuth angles (rad); None: the azimuths stay where they are
        self._command_ns: int | None = None  # real time: steady ns of the last valid command (or of the start)
        self._timed_out = False  # real time: thrusters at 0 N for want of a fresh command
        self.command_timeouts = 0  # real time: how many times the timeout tripped
        self.timed_out_steps_this = 0  # real time: steps at 0 N in the current (or last) time-out
        self._timeout_ended_ns: int | None = None
        self.timed_out_steps = 0  # real time: steps integrated at 0 N because of it

        self.pub_odom = self.create_publisher(Odometry, ros.TOPIC_SIM_ODOM, ros.QOS_STEP)
        #: At sea: the waves' drift and motion, and the sensors (dp_sim.sea).
        self.sea = SeaPublisher(self, params.waves, params.sensors)
        self.pub_force = self.create_publisher(ThrusterCommand, ros.TOPIC_SIM_FORCE, ros.QOS_STEP)
        self.pub_clock = self.create_publisher(Clock, ros.CLOCK, ros.QOS_STEP) if self.lockstep else None
        self.pub_health = self.create_publisher(ThrusterHealth, ros.TOPIC_SIM_HEALTH, ros.QOS_LATCHED)
        self._publish_health()
        self.create_subscription(
            ThrusterCommand, ros.TOPIC_THRUSTER_CMD, self.on_command, ros.control_input_qos(self.lockstep)
        )
        self.create_service(SetThrusterFault, ros.SRV_SIM_FAILURE, self.on_set_failure)
        if self.gate:
            # Only a gated run listens: without a detector the topic must not exist in the graph
            # (the recorder would discover it and list it with no messages).
            self.create_subscription(FaultDetectorStatus, ros.TOPIC_FDI_STATUS, self.on_fdi_status, ros.QOS_STEP)
        self.add_on_set_parameters_callback(self._on_parameters)
        if self.lockstep:
            self.create_timer(0.1, self._gate_watch, clock=self.steady)
        self._last_applied = (0.0,) * len(self.names)
        self.step_rate = diagnostics.StepRate()
        self.diagnostics = diagnostics.Diagnostics(self, lockstep=self.lockstep)
        for i, name in enumerate(self.names):
            self.diagnostics.add(f"thruster {name}", self._thruster_task(i))
        self.diagnostics.add("rejected inputs", diagnostics.RejectionsTask(self.rejections))
        self.diagnostics.add("command timeout", self._timeout_task)
        self.diagnostics.add("step rate", diagnostics.step_rate_task(self.step_rate, self.rate, self.lockstep))
        # Its own group: the call stays pending while step callbacks run.
        self.create_service(
            RunUntil, ros.SRV_RUN_UNTIL, self.on_run_until, callback_group=MutuallyExclusiveCallbackGroup()
        )
        self._timer = None
        if not self.lockstep and self.autostart:
            self._start_realtime()

    def _thruster_task(self, i: int):
        def task(status) -> None:
            fault = self.plant.faults[i]
            status.add("applied_force_N", float(self._last_applied[i]))
            status.add("lower_limit_N", float(self.thrusters.L[i]))
            status.add("upper_limit_N", float(self.thrusters.U[i]))
            status.add("physically_failed", fault is not None)
            status.add("fault_kind", fault.kind if fault is not None else "none")
            if fault is None:
                status.summary(diagnostics.OK, "working")
            elif fault.kind == "degraded":
                status.summary(diagnostics.ERROR, f"degraded: gives {fault.efficiency:.3g} of the commanded force")
            elif fault.kind == "stuck":
                status.summary(diagnostics.ERROR, "stuck: holds a constant force whatever is commanded")
            elif fault.kind == "stuck_angle":
                status.summary(diagnostics.ERROR, "angle stuck: the azimuth no longer turns, its force still acts")
            else:
                status.summary(diagnostics.ERROR, "physically failed: gives 0 N whatever is commanded")

        return task

    def _timeout_task(self, status) -> None:
        status.add("timeout_s", float(self.command_timeout))
        status.add("timed_out", bool(self._timed_out))
        status.add("command_age_s", self._command_age_s())
        status.add("timeouts", self.command_timeouts)
        status.add("timed_out_steps", self.timed_out_steps)
        if self.lockstep:
            status.summary(diagnostics.OK, "lock-step: each step waits for its command; no timeout")
        elif self._timed_out:
            status.summary(
                diagnostics.ERROR,
                f"no valid thruster command for more than {self.command_timeout:g} s: thrusters at 0 N",
            )
        elif self.command_timeouts:
            status.summary(
                diagnostics.WARN if self._recent_timeout() else diagnostics.OK,
                f"commands fresh; timed out {self.command_timeouts} times ({self.timed_out_steps} steps at 0 N)",
            )
        else:
            status.summary(diagnostics.OK, "commands fresh")

    def _command_age_s(self) -> float:
        if self.lockstep or self._command_ns is None:
            return 0.0
        return (self.steady.now().nanoseconds - self._command_ns) / 1e9

    def _recent_timeout(self) -> bool:
        """WARN for one diagnostics period after a time-out ended, so a short one is never missed at 1 Hz."""
        return self._timeout_ended_ns is not None and self.steady.now().nanoseconds - self._timeout_ended_ns < 1.5e9

    # ------------------------------------------------------------ lock-step

    async def on_run_until(self, request, response):
        target = int(request.step)
        if not self.lockstep:
            return await self._run_realtime_until(target, response)
        already_out = target == self.k and self._published
        if target < self.k or already_out or (self.final_step is not None and target > self.final_step):
            response.success = False
            response.current_step = self.k
            response.message = f"cannot run to step {target}: at step {self.k}, final step {self.final_step}"
            return response
        future = Future()
        self._waiters.append((target, future))
        self._limit = target
        self._advance()
        await future
        response.success = True
        response.current_step = self.k
        response.message = f"at step {self.k} (t = {self.k * self.dt:.6g} s)" + (
            ", run complete" if self.k == self.final_step else ", paused"
        )
        return response

    def _on_parameters(self, params):
        from rcl_interfaces.msg import SetParametersResult

        for p in params:
            if p.name == "detector_gate":
                self.gate = bool(p.value)
                if not self.gate:
                    self.get_logger().warning("detector gate dropped: going on without the fault detector")
                    self._advance()
        return SetParametersResult(successful=True)

    def on_fdi_status(self, msg: FaultDetectorStatus) -> None:
        self._fdi_done = max(self._fdi_done, int(msg.step))
        self._advance()

    def _gated(self) -> bool:
        """True while the detector's status of step k - detector_delay is still to come."""
        if not self.gate or self.k - self.gate_delay <= self._fdi_done:
            self._gate_since = None
            return False
        if self._gate_since is None:
            self._gate_since = self.steady.now().nanoseconds
        return True

    def _gate_watch(self) -> None:
        if (
            self._gate_since is not None
            and self.gate
            and self.steady.now().nanoseconds - self._gate_since > self.gate_timeout * 1e9
        ):
            self.get_logger().error(
                f"no fault detector status for step {self.k - self.gate_delay} within {self.gate_timeout} s: "
                "going on without the detector (the run is no longer reproducible from here)"
            )
            self.gate = False
            self._gate_since = None
            self._advance()

    def _advance(self) -> None:
        """Publish the state of t_k unless the clock is held at k (the final step is always published)."""
        if self._limit is None or self._published:
            return
        if (self.k < self._limit or self.k == self.final_step) and not self._gated():
            self._publish_state()
        if self.k == self._limit:
            for _, future in [w for w in self._waiters if w[0] <= self.k]:
                future.set_result(self.k)
            self._waiters = [w for w in self._waiters if w[0] > self.k]

    def on_command(self, msg: ThrusterCommand) -> None:
        try:
            inputs.check_frame(msg.header.frame_id, ros.BODY_FRAME, "thruster command")
            if list(msg.names) and list(msg.names) != self.names:
                raise InputError(f"thruster names {list(msg.names)} differ from the configuration {self.names}")
            self.plant.check_command(msg.force)
            angles = self._angles_of(msg)
            forces = msg.force
        except InputError as exc:
            self.rejections.reject("thruster command", exc)
            forces = None
        if not self.lockstep:
            if forces is not None:
                self._held = tuple(msg.force)
                self._held_angle = angles
                self._command_ns = self.steady.now().nanoseconds
                if self._timed_out:
                    self._timed_out = False
                    self._timeout_ended_ns = self._command_ns
                    self.get_logger().warning(
                        f"thruster commands resumed after {self.timed_out_steps_this} steps at 0 N: following them again"
                    )
            return
        k = ros.step_of(msg.header.stamp, self.rate)
        if k != self.k or not self._published:
            if k > self.k:
                self.get_logger().warning(f"command for step {k} while at step {self.k}: ignored")
            return  # else a late duplicate of a finished step
        if forces is not None:
            self._held_angle = angles
        applied = self._step(self._held if forces is None else tuple(msg.force), msg.header.stamp)
        self._advance()  # the next state first: it is the lock-step critical path
        self.pub_force.publish(applied)
        self.diagnostics.tick(ros.stamp_ns(msg.header.stamp))

    # ------------------------------------------------------------ real time

    def _start_realtime(self) -> None:
        """Step on the wall clock, once every subscriber of the state seen in the graph is matched by our writer.

        In real time the control path reads volatile (``contract.QOS_CONTROL_LIVE``):
        a state published before navigation's reader is matched here is lost to
        it, and the drives would time out at the start. Across hosts that match
        comes up to a second after the other host's discovery says the graph is
        complete. At most ``START_MATCH_GRACE_S`` is waited; then it starts anyway,
        saying so.
        """
        started = self.steady.now().nanoseconds
        self._timer = self.create_timer(0.01, lambda: self._start_when_matched(started), clock=self.steady)

    def _start_when_matched(self, started_ns: int) -> None:
        seen = self.count_subscribers(ros.TOPIC_SIM_ODOM)
        matched = self.pub_odom.get_subscription_count()
        waited = (self.steady.now().nanoseconds - started_ns) * 1e-9
        if matched < seen and waited < START_MATCH_GRACE_S:
            return
        if matched < seen:
            self.get_logger().warning(
                f"starting with {matched} of the {seen} subscribers of {self.pub_odom.topic_name} "
                f"matched after {waited:.1f} s: the others miss the first states"
            )
        self._timer.cancel()
        self.destroy_timer(self._timer)
        # The graph has one timeout from the first step to deliver its first command.
        self._command_ns = self.steady.now().nanoseconds
        self._publish_state()
        self._timer = self.create_timer(self.dt, self._tick)

    async def _run_realtime_until(self, target: int, response):
        """Real time: step on the wall clock from now until step ``target``, then stop."""
        if self._timer is not None or target <= self.k:
            response.success = False
            response.current_step = self.k
            response.message = (
                f"cannot run to step {target}: {'already running' if self._timer is not None else f'at step {self.k}'}"
            )
            return response
        future = Future()
        self._waiters.append((target, future))
        self._limit = target
        self._start_realtime()
        await future
        response.success = True
        response.current_step = self.k
        response.message = f"at step {self.k} after {self.k} real-time steps, stopped"
        return response

    def _fresh_command(self) -> tuple:
        """Real time: the held command while it is fresh, else 0 N on every thruster (and say so once)."""
        if self._command_age_s() <= self.command_timeout:
            return self._held
        if not self._timed_out:
            self._timed_out = True
            self.command_timeouts += 1
            self.timed_out_steps_this = 0
            self._held = (0.0,) * len(self.names)  # nothing stale is ever applied again
            self.get_logger().error(
                f"last valid thruster command is {self._command_age_s():.2f} s old (> command_timeout "
                f"{self.command_timeout:g} s): thrusters at 0 N until a fresh command arrives"
            )
        self.timed_out_steps += 1
        self.timed_out_steps_this += 1
        return self._held

    def _tick(self) -> None:
        applied = self._step(self._fresh_command(), self.get_clock().now().to_msg())
        self._publish_state()
        self.pub_force.publish(applied)
        if self._limit is not None and self.k >= self._limit:
            self._timer.cancel()
            for _, future in self._waiters:
                future.set_result(self.k)
            self._waiters = []

    # ------------------------------------------------------------ shared

    def _angles_of(self, msg: ThrusterCommand) -> tuple | None:
        """The command's angles for the azimuths (None on a vessel without), or InputError.

        A fixed thruster's entry is its direction, for readers only; but a
        NaN anywhere is a broken command. An azimuth vessel needs the angles.
        """
        angle = list(msg.angle)
        if angle or self.plant.thrusters.azimuths:
            self.plant.check_angles(angle)
        return tuple(angle) if self.plant.thrusters.azimuths else None

    def _step(self, u_cmd, stamp) -> ThrusterCommand:
        """Integrate one step with ``u_cmd`` held; returns the applied-force message to publish."""
        tau_wave = self.sea.drift(self.k, self.k * self.dt, self.plant.eta, stamp)
        applied = self.plant.step(u_cmd, self.dt, self.substeps, self._held_angle, tau_wave)
        self._last_applied = applied
        self.step_rate.step()
        if self.lockstep:
            self._held = tuple(u_cmd)
        out = ThrusterCommand()
        out.header.stamp = stamp
        out.header.frame_id = ros.BODY_FRAME
        out.names = self.names
        out.force = list(self.plant.measure(applied))
        out.angle = list(self.plant.last_angles)
        self.k += 1
        self._published = False
        return out

    def _publish_state(self) -> None:
        stamp = ros.step_stamp(self.k, self.rate) if self.lockstep else self.get_clock().now().to_msg()
        self.sea.state(self.k, self.k * self.dt, self.plant.eta, stamp, self.lockstep, self.rate)
        self.pub_odom.publish(ros.odometry(self.plant.eta, self.plant.nu, stamp))
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(clock=stamp))
        self._published = True

    def _publish_health(self) -> None:
        """The physical state of the thrusters (true = working), stamped with the current step's time."""
        msg = ThrusterHealth()
        msg.header.stamp = ros.step_stamp(self.k, self.rate) if self.lockstep else self.get_clock().now().to_msg()
        msg.header.frame_id = ros.BODY_FRAME
        msg.names = self.names
        msg.healthy = [not f for f in self.plant.failed]
        msg.effectiveness = [
            1.0 if f is None else f.efficiency if f.kind == "degraded" else 0.0 for f in self.plant.faults
        ]
        try:
            self.configurations.configuration_for(msg.healthy)
            msg.fully_actuated = True
        except UnderactuatedError:
            msg.fully_actuated = False
        self.pub_health.publish(msg)
        return msg

    def on_set_failure(self, request, response):
        """Physical fault injection: from the next step the thruster is failed, stuck or degraded, whatever is commanded."""
        response.names = self.names
        try:
            index = self.thrusters.index(request.thruster)
            kind = request.kind or "failed"
            fault = None
            if request.failed:
                fault = ThrusterFault(
                    kind,
                    float(request.stuck_force) if request.use_stuck_force else None,
                    float(request.efficiency) if kind == "degraded" else 0.0,
                )
            self.plant.check_fault(index, fault)
        except KeyError as exc:
            response.success = False
            response.message = f"refused, state unchanged: {exc.args[0]}"
        except ConfigError as exc:
            response.success = False
            response.message = f"refused, state unchanged: {exc}"
        else:
            self.plant.set_fault(index, fault)
            response.success = True
            response.held_force = self.plant.stuck_force(index) if fault is not None and fault.kind == "stuck" else 0.0
            what = (
                "restored"
                if fault is None
                else {
                    "failed": "failed",
                    "stuck": f"stuck at {response.held_force:.6g} N",
                    "degraded": f"degraded to {fault.efficiency:.3g}",
                    "stuck_angle": f"angle-stuck at {math.degrees(self.plant.last_angles[index]):.6g} deg",
                }[fault.kind]
            )
            response.message = (
                f"{self.names[index]} physically {what} at step {self.k}; "
                "accommodation (B, B-dagger) is the fault manager's; b_pinv is empty here"
            )
            self.get_logger().info(response.message)
        health = self._publish_health()
        response.healthy = health.healthy
        response.fully_actuated = health.fully_actuated
        return response


def main(argv=None) -> int:
    return ros.main(VehicleSimNode, argv, coroutines=True)  # async def service callbacks


if __name__ == "__main__":
    sys.exit(main())
