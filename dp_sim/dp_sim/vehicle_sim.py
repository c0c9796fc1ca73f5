"""``vehicle_sim`` node: the vehicle (1)/(5) in a current, driven by ``/dp/thruster_cmd``.

Publishes ``dp/sim/odom`` (ground truth) and ``dp/sim/thruster_force`` (the
forces that acted: clipped to the limits, 0 N for a physically failed
thruster), and ``diagnostics``. Serves ``dp/sim/set_thruster_failure``
(physical fault injection, separate from accommodation) and
``dp/sim/run_until``. Names are relative: resolved in the node's namespace.

Lock-step (default): the simulator owns time and publishes ``/clock``. Step
``k`` completes only when the command stamped ``t_k`` has arrived; the plant
then integrates over ``[t_k, t_{k+1})`` and the state at ``t_{k+1}`` goes out.
``run_until`` lets a script stop the clock at a step to apply events there.
Real time: a wall-clock timer at ``control_rate`` integrates with the latest
command held (zero-order hold). With ``autostart: false`` (what ``dp-run``
sets) the timer starts only when ``run_until`` asks for a step, and stops
there: a run of ``duration`` lasts exactly ``duration * control_rate`` steps.
"""

from __future__ import annotations

import math
import sys

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from nav_msgs.msg import Odometry

from dp_graph import ros
from dp_core.config import load_vehicle
from dp_core.errors import InputError, UnderactuatedError
from dp_core.plant import Plant
from dp_core.vehicle import Current
from dp_graph import diagnostics
from dp_interfaces.msg import ThrusterCommand, ThrusterHealth
from dp_interfaces.srv import RunUntil, SetThrusterFault


class VehicleSimNode(Node):
    def __init__(self, **kwargs):
        super().__init__("vehicle_sim", **kwargs)
        common = ros.declare_common(self)
        self.rate = common["control_rate"]
        self.lockstep = common["lockstep"]
        self.substeps = ros.declare(self, "sim_substeps", 10, "RK4 steps of the plant per control step", low=1, high=10000)
        speed = ros.declare(self, "current.speed", 0.0, "current speed V_c (m/s)", low=0.0, high=20.0)
        direction = ros.declare(self, "current.direction_deg", 0.0, "NED direction the current flows toward (deg)", low=-360.0, high=360.0)
        eta0 = (
            ros.declare(self, "initial.n", 0.0, "initial north position (m)", low=-1e6, high=1e6),
            ros.declare(self, "initial.e", 0.0, "initial east position (m)", low=-1e6, high=1e6),
            math.radians(ros.declare(self, "initial.psi_deg", 0.0, "initial heading (deg)", low=-360.0, high=360.0)),
        )
        self.duration = ros.declare(
            self, "duration", 0.0, "lock-step: run length (s); the state at t_N = duration is the last; 0: no end",
            low=0.0, high=1.0e7,
        )
        self.autostart = ros.declare(
            self, "autostart", True,
            "real time: start stepping at once; false: wait for run_until and stop at its step (dp-run)",
        )
        vehicle = load_vehicle(common["vehicle_file"])
        self.names = list(vehicle.thrusters.names)
        self.thrusters = vehicle.thrusters
        self.configurations = vehicle.allocator()  # only to tell whether the working set is fully actuated
        self.plant = Plant(vehicle.model, vehicle.thrusters, Current(speed, math.radians(direction)), eta0)
        self.dt = 1.0 / self.rate
        self.final_step = round(self.duration * self.rate) if self.duration > 0.0 else None
        self.rejections = ros.Rejections(self)

        self.k = 0                      # the plant is at t_k
        self._published = False         # odometry of t_k is out
        self._limit: int | None = None  # lock-step: pause when reaching this step
        self._waiters: list[tuple[int, Future]] = []
        self._held = (0.0,) * len(self.names)  # real time: the command held

        self.pub_odom = self.create_publisher(Odometry, ros.TOPIC_SIM_ODOM, ros.QOS_STEP)
        self.pub_force = self.create_publisher(ThrusterCommand, ros.TOPIC_SIM_FORCE, ros.QOS_STEP)
        self.pub_clock = self.create_publisher(Clock, ros.CLOCK, ros.QOS_STEP) if self.lockstep else None
        self.pub_health = self.create_publisher(ThrusterHealth, ros.TOPIC_SIM_HEALTH, ros.QOS_LATCHED)
        self._publish_health()
        self.create_subscription(ThrusterCommand, ros.TOPIC_THRUSTER_CMD, self.on_command, ros.QOS_STEP)
        self.create_service(SetThrusterFault, ros.SRV_SIM_FAILURE, self.on_set_failure)
        self._last_applied = (0.0,) * len(self.names)
        self.step_rate = diagnostics.StepRate()
        self.diagnostics = diagnostics.Diagnostics(self, lockstep=self.lockstep)
        for i, name in enumerate(self.names):
            self.diagnostics.add(f"thruster {name}", self._thruster_task(i))
        self.diagnostics.add("rejected inputs", diagnostics.RejectionsTask(self.rejections))
        self.diagnostics.add("step rate", diagnostics.step_rate_task(self.step_rate, self.rate, self.lockstep))
        # Its own group: the call stays pending while step callbacks run.
        self.create_service(RunUntil, ros.SRV_RUN_UNTIL, self.on_run_until, callback_group=MutuallyExclusiveCallbackGroup())
        self._timer = None
        if not self.lockstep and self.autostart:
            self._start_realtime()

    def _thruster_task(self, i: int):
        def task(status) -> None:
            failed = bool(self.plant.failed[i])
            status.add("applied_force_N", float(self._last_applied[i]))
            status.add("lower_limit_N", float(self.thrusters.L[i]))
            status.add("upper_limit_N", float(self.thrusters.U[i]))
            status.add("physically_failed", failed)
            if failed:
                status.summary(diagnostics.ERROR, "physically failed: gives 0 N whatever is commanded")
            else:
                status.summary(diagnostics.OK, "working")
        return task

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

    def _advance(self) -> None:
        """Publish the state of t_k unless the clock is held at k (the final step is always published)."""
        if self._limit is None or self._published:
            return
        if self.k < self._limit or self.k == self.final_step:
            self._publish_state()
        if self.k == self._limit:
            for target, future in [w for w in self._waiters if w[0] <= self.k]:
                future.set_result(self.k)
            self._waiters = [w for w in self._waiters if w[0] > self.k]

    def on_command(self, msg: ThrusterCommand) -> None:
        try:
            if list(msg.names) and list(msg.names) != self.names:
                raise InputError(f"thruster names {list(msg.names)} differ from the configuration {self.names}")
            forces = self.plant.applied_forces(msg.force)  # validates length and finiteness
        except InputError as exc:
            self.rejections.reject("thruster command", exc)
            forces = None
        if not self.lockstep:
            if forces is not None:
                self._held = tuple(msg.force)
            return
        k = ros.step_of(msg.header.stamp, self.rate)
        if k != self.k or not self._published:
            if k > self.k:
                self.get_logger().warning(f"command for step {k} while at step {self.k}: ignored")
            return  # else a late duplicate of a finished step
        applied = self._step(self._held if forces is None else tuple(msg.force), msg.header.stamp)
        self._advance()  # the next state first: it is the lock-step critical path
        self.pub_force.publish(applied)
        self.diagnostics.tick(ros.stamp_ns(msg.header.stamp))

    # ------------------------------------------------------------ real time

    def _start_realtime(self) -> None:
        self._publish_state()
        self._timer = self.create_timer(self.dt, self._tick)

    async def _run_realtime_until(self, target: int, response):
        """Real time: step on the wall clock from now until step ``target``, then stop."""
        if self._timer is not None or target <= self.k:
            response.success = False
            response.current_step = self.k
            response.message = f"cannot run to step {target}: {'already running' if self._timer is not None else f'at step {self.k}'}"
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

    def _tick(self) -> None:
        applied = self._step(self._held, self.get_clock().now().to_msg())
        self._publish_state()
        self.pub_force.publish(applied)
        if self._limit is not None and self.k >= self._limit:
            self._timer.cancel()
            for _, future in self._waiters:
                future.set_result(self.k)
            self._waiters = []

    # ------------------------------------------------------------ shared

    def _step(self, u_cmd, stamp) -> ThrusterCommand:
        """Integrate one step with ``u_cmd`` held; returns the applied-force message to publish."""
        applied = self.plant.step(u_cmd, self.dt, self.substeps)
        self._last_applied = applied
        self.step_rate.step()
        if self.lockstep:
            self._held = tuple(u_cmd)
        out = ThrusterCommand()
        out.header.stamp = stamp
        out.header.frame_id = ros.BODY_FRAME
        out.names = self.names
        out.force = list(applied)
        self.k += 1
        self._published = False
        return out

    def _publish_state(self) -> None:
        stamp = ros.step_stamp(self.k, self.rate) if self.lockstep else self.get_clock().now().to_msg()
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
        try:
            self.configurations.configuration_for(msg.healthy)
            msg.fully_actuated = True
        except UnderactuatedError:
            msg.fully_actuated = False
        self.pub_health.publish(msg)
        return msg

    def on_set_failure(self, request, response):
        """Physical fault injection: the thruster gives 0 N from the next step on, whatever is commanded."""
        response.names = self.names
        try:
            index = self.thrusters.index(request.thruster)
        except KeyError as exc:
            response.success = False
            response.message = f"refused, state unchanged: {exc.args[0]}"
        else:
            self.plant.set_failed(index, request.failed)
            response.success = True
            response.message = (
                f"{self.names[index]} physically {'failed' if request.failed else 'restored'} at step {self.k}; "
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
