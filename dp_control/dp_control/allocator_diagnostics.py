"""The allocator's ``diagnostics``: per-thruster health, saturation, watchdog, rejected inputs, step rate.

Kept apart from the node so that the node stays plumbing. Saturation is WARN
while ``alpha < 1`` has lasted longer than ``saturation_warn_time`` (a
parameter, 2 s by default: a set-point step saturates briefly by design; a
demand the thrusters cannot meet for seconds is worth a look).
"""

from __future__ import annotations

from dp_graph import diagnostics, ros


class AllocatorDiagnostics:
    def __init__(self, node):
        self.node = node
        self.warn_after = ros.declare(
            node,
            "saturation_warn_time",
            2.0,
            "diagnostics: saturation is WARN once alpha < 1 has lasted longer than this (s)",
            low=0.0,
            high=3600.0,
        )
        self.step_rate = diagnostics.StepRate()
        self._alpha = 1.0
        self._alpha_min = 1.0
        self._saturated_since_ns: int | None = None
        self._now_ns = 0
        self._forces = (0.0,) * len(node.names)
        self.diag = diagnostics.Diagnostics(node, lockstep=node.lockstep)
        limits = node.vehicle_thrusters
        for i, name in enumerate(node.names):
            self.diag.add(f"thruster {name}", self._thruster_task(i, float(limits.L[i]), float(limits.U[i])))
        self.diag.add("saturation", self._saturation)
        self.diag.add("watchdog", self._watchdog)
        self.diag.add("rejected inputs", diagnostics.RejectionsTask(node.rejections))
        self.diag.add("step rate", diagnostics.step_rate_task(self.step_rate, node.rate, node.lockstep))

    def after_step(self, allocation, stamp_ns: int, tick: bool) -> None:
        """Account one published allocation (``stamp_ns``: the step's time); in lock-step maybe publish."""
        self.step_rate.step()
        self._now_ns = stamp_ns
        self._alpha = allocation.alpha
        self._alpha_min = min(self._alpha_min, allocation.alpha)
        self._forces = allocation.u
        if allocation.alpha < 1.0:
            if self._saturated_since_ns is None:
                self._saturated_since_ns = stamp_ns
        else:
            self._saturated_since_ns = None
        if tick:
            self.diag.tick(stamp_ns)

    def _thruster_task(self, i: int, lower: float, upper: float):
        def task(status) -> None:
            healthy = bool(self.node.allocator.healthy[i])
            status.add("commanded_force_N", float(self._forces[i]))
            status.add("lower_limit_N", lower)
            status.add("upper_limit_N", upper)
            status.add("in_allocation", healthy)
            status.add("effectiveness", 1.0 if healthy else 0.0)
            if not healthy:
                status.summary(diagnostics.ERROR, "failed: out of the allocation (B and B-dagger without it)")
            else:
                status.summary(diagnostics.OK, "in the allocation")

        return task

    def _saturation(self, status) -> None:
        since = self._saturated_since_ns
        lasted = (self._now_ns - since) * 1e-9 if since is not None else 0.0
        status.add("alpha", float(self._alpha))
        status.add("alpha_min_last_period", float(self._alpha_min))
        status.add("saturated_for_s", lasted)
        status.add("warn_after_s", float(self.warn_after))
        status.add("anti_windup", bool(self.node.anti_windup))
        self._alpha_min = self._alpha
        if since is not None and lasted > self.warn_after:
            status.summary(
                diagnostics.WARN, f"alpha < 1 for {lasted:.1f} s (> {self.warn_after:g} s): the demand is scaled down"
            )
        elif since is not None:
            status.summary(diagnostics.OK, f"alpha = {self._alpha:.3f} for {lasted:.1f} s")
        else:
            status.summary(diagnostics.OK, "not saturated (alpha = 1)")

    def _watchdog(self, status) -> None:
        node = self.node
        status.add("timeout_s", float(node.watchdog_timeout))
        status.add("tripped", bool(node._watchdog_tripped))
        if node.lockstep:
            status.summary(diagnostics.OK, "lock-step: not armed (the simulator waits for every command)")
            return
        if node._last_rx_ns is not None:
            status.add("tau_uc_age_s", (node.get_clock().now().nanoseconds - node._last_rx_ns) * 1e-9)
        status.add("held_before_health", int(node.held_demands))
        if node.awaiting_since_ns is not None and node.held_demands:
            status.summary(
                diagnostics.WARN,
                f"holding thrust: no thruster health and no configuration yet (at most {node.health_wait:g} s)",
            )
        elif node._watchdog_tripped:
            status.summary(
                diagnostics.ERROR, f"tripped: tau_uc older than {node.watchdog_timeout:g} s, commanding zero thrust"
            )
        elif node._last_rx_ns is None:
            status.summary(diagnostics.OK, "armed, no tau_uc received yet")
        else:
            status.summary(diagnostics.OK, "armed")
