"""``fault_manager`` node: fault accommodation by swapping ``B`` and ``B†`` at runtime (§3.5).

Serves ``dp/fault_manager/set_thruster_fault`` (SetThrusterFault) and
publishes ``dp/thruster_health`` (transient-local, so late joiners get the
current state) and ``diagnostics`` (1 Hz, wall clock: a failed thruster is
ERROR). Names are relative: resolved in the node's namespace.

How it reaches the allocator: a service call, ``/dp/allocator/set_config``.
A service gives an acknowledgement (the reply is sent only after the
allocator has adopted the matrices, so our own reply can promise that) and a
refusal path with a reason; a parameter update would also acknowledge but
cannot return the new ``B†``, and a latched topic would need a second topic
for the acknowledgement. The rank check is done here first, against the same
precomputed configurations, so a refused request never reaches the allocator,
and again in the allocator, which owns the matrices.

Restarts (real time, ``dp-run --respawn``). The fault manager follows
``dp/allocation`` and keeps the allocator's configuration equal to the
accommodated one: when the allocator reports another effectiveness for
``RESYNC_AFTER`` consecutive steps (a restarted allocator starts nominal), the
configuration is sent again. A restarted fault manager has lost its state: it
takes the one the allocator reports in its first ``dp/allocation`` as the
accommodated state (and republishes ``dp/thruster_health``), instead of
pushing its nominal start state over a live accommodation. The stuck
thrusters' known forces are not in ``dp/allocation``: the allocator keeps
them, but a restarted fault manager's diagnostics show 0 N.
"""

from __future__ import annotations

import sys

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from dp_core.accommodation import Accommodation
from dp_core.config import load_vehicle
from dp_core.errors import InputError, UnderactuatedError
from dp_graph import diagnostics, ros
from dp_interfaces.msg import AllocationStatus, ThrusterHealth
from dp_interfaces.srv import SetAllocatorConfig, SetThrusterFault

#: Consecutive allocations with another effectiveness after which the configuration is sent again.
RESYNC_AFTER = 3
#: Seconds between two resends at the least.
RESYNC_INTERVAL_S = 0.5


class FaultManagerNode(ros.WithoutDefaultEventHandlers, Node):
    def __init__(self, **kwargs):
        super().__init__("fault_manager", **kwargs)
        common = ros.declare_common(self)
        self.rate = common["control_rate"]
        self.lockstep = common["lockstep"]
        self.allocator_timeout = ros.declare(
            self,
            "allocator_timeout",
            5.0,
            "how long to wait for the allocator to adopt a configuration (s)",
            low=0.1,
            high=120.0,
        )
        vehicle = load_vehicle(common["vehicle_file"])
        self.thrusters = vehicle.thrusters
        self.model = vehicle.configurations()  # the same precomputed configurations the allocator holds
        self.accommodation_check = Accommodation(self.model)  # the allocator's own checks, for reports and requests
        self.rejections = ros.Rejections(self)
        self.healthy = [True] * len(self.thrusters)
        self.effectiveness = [1.0] * len(self.thrusters)
        self.known_force = [0.0] * len(self.thrusters)
        self.pub_health = self.create_publisher(ThrusterHealth, ros.TOPIC_HEALTH, ros.QOS_LATCHED)
        # The service callback awaits the allocator's reply and its own polling
        # timers; a callback group holds its callbacks while one is pending, so
        # the client and the timers get a group of their own.
        self.wait_group = MutuallyExclusiveCallbackGroup()
        # Time-outs run on a steady clock: with use_sim_time the node's clock
        # stands still while a lock-step run is held for this very call.
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.client = self.create_client(SetAllocatorConfig, ros.SRV_ALLOCATOR_CONFIG, callback_group=self.wait_group)
        self.create_service(SetThrusterFault, ros.SRV_FAULT, self.on_set_fault)
        self._busy = False  # a request is being applied: the allocation may lag it
        self._learned = self.lockstep  # real time: the first allocation seen decides the state (a restart)
        self._mismatch = 0  # consecutive allocations disagreeing with the accommodated state
        self._resync = None  # future of a configuration being sent again
        self._resync_ns = None  # steady ns of the last resend
        self._last_step = None  # the allocator's last reported step (real time: counts from its start)
        self._restarted = False  # the allocator restarted: send the configuration even if the effectiveness agrees
        self.resyncs = 0
        if not self.lockstep:
            self.create_subscription(AllocationStatus, ros.TOPIC_ALLOCATION, self.on_allocation, ros.QOS_MONITOR)
        # The nominal state at start: in lock-step it holds from step 0 (sim time 0). In real
        # time it waits for the allocator's first report: a restarted fault manager must not
        # announce "all healthy" over a live accommodation (the detector would reset on it).
        if self.lockstep:
            self._publish_health(0, at_start=True)
        # Wall clock in both modes, like its time-outs: it has no steps to count.
        self.diagnostics = diagnostics.Diagnostics(self, lockstep=False)
        for i, name in enumerate(self.thrusters.names):
            self.diagnostics.add(f"thruster {name}", self._thruster_task(i))
        self.diagnostics.add("rejected inputs", diagnostics.RejectionsTask(self.rejections))

    def _thruster_task(self, i: int):
        def task(status) -> None:
            e = self.effectiveness[i]
            status.add("accommodated_failed", not self.healthy[i])
            status.add("effectiveness", float(e))
            status.add("known_force_N", float(self.known_force[i]) if self.known_force else 0.0)
            status.add("fully_actuated", True)  # only fully actuated sets are ever adopted
            if not self.healthy[i]:
                status.summary(diagnostics.ERROR, "failed: accommodated, the allocator runs without it")
            elif e < 1.0:
                status.summary(diagnostics.WARN, f"degraded: accommodated with effectiveness {e:.3g}")
            else:
                status.summary(diagnostics.OK, "healthy")

        return task

    def _publish_health(self, effective_step: int, at_start: bool = False) -> None:
        """The accommodated health, stamped with the time of the step from which it acts (lock-step), else now."""
        msg = ThrusterHealth()
        stepped = effective_step > 0 or at_start
        msg.header.stamp = ros.step_stamp(effective_step, self.rate) if stepped else self.get_clock().now().to_msg()
        msg.header.frame_id = ros.BODY_FRAME
        msg.names = list(self.thrusters.names)
        msg.healthy = list(self.healthy)
        msg.effectiveness = [float(e) for e in self.effectiveness]
        msg.fully_actuated = True  # only fully actuated sets are ever adopted
        self.pub_health.publish(msg)

    def _fill(self, response, success: bool, message: str):
        response.success = success
        response.message = message
        response.names = list(self.thrusters.names)
        response.healthy = list(self.healthy)
        response.effectiveness = list(self.effectiveness)
        response.fully_actuated = True
        response.b_pinv = [] if self.model.azimuthal else self.model.B_pinv.ravel().tolist()
        if success:
            self.get_logger().info(message)
        else:
            self.get_logger().warning(message)
        return response

    async def on_set_fault(self, request, response):
        self._busy = True
        try:
            return await self._set_fault(request, response)
        finally:
            self._busy = False
            self._mismatch = 0

    async def _set_fault(self, request, response):
        try:
            index = self.thrusters.index(request.thruster)
        except KeyError as exc:
            return self._fill(response, False, f"refused, state unchanged: {exc.args[0]}")
        name = self.thrusters.names[index]
        kind = request.kind or "failed"
        if request.failed and kind not in ("failed", "stuck", "degraded", "stuck_angle"):
            return self._fill(
                response,
                False,
                f"refused, state unchanged: kind must be failed, stuck, degraded or stuck_angle, got {kind!r}",
            )
        if request.failed and kind == "stuck_angle" and not self.thrusters.thrusters[index].azimuth:
            return self._fill(
                response, False, f"refused, state unchanged: stuck_angle is an azimuth's fault; {name} is fixed"
            )
        if request.failed and kind == "degraded" and not 0.0 < request.efficiency < 1.0:
            return self._fill(
                response,
                False,
                f"refused, state unchanged: a degraded efficiency must lie in (0, 1), got {request.efficiency}",
            )
        effectiveness = list(self.effectiveness)
        known = list(self.known_force)
        effectiveness[index] = 1.0 if not request.failed else request.efficiency if kind == "degraded" else 0.0
        known[index] = float(request.stuck_force) if request.failed and kind == "stuck" else 0.0
        try:
            self.model.configuration_for(effectiveness=effectiveness)
            # The allocator's own check: a stuck force far past the limits is refused here already,
            # one a little past them (an estimate from noisy feedback) is the limit.
            _, known = self.accommodation_check.check(effectiveness, known)
        except (UnderactuatedError, InputError) as exc:
            return self._fill(response, False, f"refused, state unchanged: {exc}")
        if not await self._within_timeout(self.client.service_is_ready):
            return self._fill(
                response,
                False,
                f"refused, state unchanged: allocator service {ros.SRV_ALLOCATOR_CONFIG} is not available",
            )
        # Real time acts at once (the allocator ignores the step too); a stamp of step 2**64 - 1 cannot be sent.
        step = int(request.effective_step) if self.lockstep else 0
        future = self.client.call_async(
            SetAllocatorConfig.Request(
                healthy=[e > 0.0 for e in effectiveness],
                effectiveness=effectiveness,
                known_force=known,
                effective_step=step,
            )
        )
        if not await self._within_timeout(future.done):
            self.client.remove_pending_request(future)
            return self._fill(
                response,
                False,
                f"refused, state unchanged: the allocator did not answer within {self.allocator_timeout} s",
            )
        reply = future.result()
        if reply is None or not reply.success:
            why = reply.message if reply is not None else "no reply"
            return self._fill(response, False, f"refused by the allocator, state unchanged: {why}")
        self.effectiveness = list(reply.effectiveness) if len(reply.effectiveness) else effectiveness
        self.known_force = known
        self.healthy = [e > 0.0 for e in self.effectiveness]
        self.model.set_effectiveness(self.effectiveness)
        self._learned = True  # our own state from now on, whatever an allocation in flight says
        self._publish_health(step)
        verb = (
            "restored"
            if not request.failed
            else {
                "failed": "failed",
                "stuck": f"stuck at {request.stuck_force:.4g} N",
                "degraded": f"degraded to {request.efficiency:.3g}",
                "stuck_angle": "out: its angle is stuck",
            }[kind]
        )
        by = f" (reported by {request.source})" if request.source else ""
        self.diagnostics.publish()  # at once, not at the next tick: a run may be shorter than a period
        return self._fill(
            response,
            True,
            f"{name} {verb}{by}; allocator: {reply.message}",
        )

    def on_allocation(self, msg: AllocationStatus) -> None:
        """Real time: adopt the allocator's state once after our start; later, re-send ours if it differs."""
        try:
            # Not the allocator's (another length, NaN, outside [0, 1]): never adopted, never a resend.
            self.accommodation_check.check(msg.effectiveness)
        except InputError as exc:
            self.rejections.reject("allocation report", exc)
            return
        if self._busy:
            return
        reported = [float(e) for e in msg.effectiveness]
        if self._last_step is not None and msg.step < self._last_step:
            # Its step count began again: a new allocator, which may have taken the effectiveness
            # from dp/thruster_health but not a stuck thruster's known force.
            self._restarted = any(f != 0.0 for f in self.known_force)
        self._last_step = msg.step
        if not self._learned:
            self._learned = True
            if reported == self.effectiveness:
                self._publish_health(0)
            else:
                self.effectiveness = reported
                self.healthy = [e > 0.0 for e in reported]
                self.model.set_effectiveness(reported)
                self._publish_health(0)
                self.get_logger().warning(
                    f"started while the allocator runs without {self._failed_names() or 'no thruster'} "
                    f"(effectiveness {reported}): taking that as the accommodated state"
                )
                self.diagnostics.publish()
            return
        if reported == self.effectiveness and not self._restarted:
            self._mismatch = 0
            return
        self._mismatch += 1
        if (self._mismatch < RESYNC_AFTER and not self._restarted) or (
            self._resync is not None and not self._resync.done()
        ):
            return
        if not self.client.service_is_ready():
            return
        now = self.steady.now().nanoseconds
        if self._resync_ns is not None and now - self._resync_ns < RESYNC_INTERVAL_S * 1e9:
            return  # allocations from before the last resend may still be arriving
        self._resync_ns = now
        self._mismatch = 0
        self._restarted = False
        self.resyncs += 1
        why = (
            "the allocator restarted (its step count began again)"
            if reported == self.effectiveness
            else f"the allocator reports effectiveness {reported}, "
            f"not the accommodated {self.effectiveness} (restarted?)"
        )
        self.get_logger().warning(f"{why}: sending the configuration again ({self.resyncs} so far)")
        self._resync = self.client.call_async(
            SetAllocatorConfig.Request(
                healthy=list(self.healthy),
                effectiveness=list(self.effectiveness),
                known_force=list(self.known_force),
                effective_step=0,
            )
        )

    def _failed_names(self) -> str:
        return ", ".join(n for n, h in zip(self.thrusters.names, self.healthy) if not h)

    async def _within_timeout(self, predicate) -> bool:
        """Yield to the executor until ``predicate()`` holds or ``allocator_timeout`` passes."""
        deadline = self.steady.now().nanoseconds + int(self.allocator_timeout * 1e9)
        while not predicate():
            if self.steady.now().nanoseconds >= deadline:
                return False
            await _sleep(self, 0.002)
        return True


async def _sleep(node: Node, seconds: float) -> None:
    """Yield to the executor for ``seconds`` (a one-shot timer completing a future)."""
    from rclpy.task import Future

    future = Future()

    def done():
        timer.cancel()
        future.set_result(None)

    timer = node.create_timer(seconds, done, callback_group=node.wait_group, clock=node.steady)
    await future
    node.destroy_timer(timer)


def main(argv=None) -> int:
    return ros.main(FaultManagerNode, argv, coroutines=True)  # async def service callbacks


if __name__ == "__main__":
    sys.exit(main())
