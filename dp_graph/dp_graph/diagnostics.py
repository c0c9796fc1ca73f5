"""``diagnostics`` (diagnostic_msgs/DiagnosticArray) from every node, at 1 Hz of the clock it uses.

What every ROS monitoring tool reads. Each node registers tasks; each task
fills one :class:`Status` (a level, a message, key/value pairs with the unit
in the key: ``applied_force_N``, ``saturated_for_s``). Status names are
``<node>: <task>`` with the node's fully qualified name (without the leading
``/``), so statuses of a fleet never collide; the hardware id is the
vehicle's namespace (``dp`` when there is none).

Clocks. A node on wall-clock timers publishes from a 1 Hz timer. A lock-step
node has no clock of its own but the step stamps (sim time): it calls
:meth:`Diagnostics.tick` with each step's stamp, which publishes once per
second of sim time, after the step's own outputs, and costs one integer
comparison on the other steps. Nodes without steps (fault manager,
navigation, recorder) use a wall-clock timer in both modes.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from dp_graph import contract, names

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE


def _format(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


class Status:
    """One DiagnosticStatus being filled: the worst level given wins, its message with it."""

    OK, WARN, ERROR = OK, WARN, ERROR

    def __init__(self, name: str, hardware_id: str):
        self.msg = DiagnosticStatus(level=OK, name=name, message="", hardware_id=hardware_id)

    def summary(self, level, message: str) -> None:
        """Raise the level to ``level`` (never lower it) and say why."""
        if level >= self.msg.level or not self.msg.message:
            self.msg.level = max(level, self.msg.level)
            self.msg.message = message

    def add(self, key: str, value) -> None:
        """A key/value pair; put the unit in the key (``force_N``, ``age_s``)."""
        self.msg.values.append(KeyValue(key=key, value=_format(value)))


class StepRate:
    """Steps per second of wall-clock time over the last diagnostics period (from the first step on)."""

    def __init__(self):
        self.steps = 0
        self._mark: tuple[int, float] | None = None  # (steps, time) at the last reading, or the first step

    def step(self) -> None:
        if self._mark is None:
            self._mark = (0, time.monotonic())
        self.steps += 1

    def rate(self) -> float:
        if self._mark is None:
            return 0.0
        now = time.monotonic()
        steps0, t0 = self._mark
        self._mark = (self.steps, now)
        return (self.steps - steps0) / (now - t0) if now > t0 else 0.0


def step_rate_task(step_rate: StepRate, expected_hz: float, lockstep: bool):
    """A task: steps per wall-clock second; WARN in real time below 90 % of ``expected_hz``."""

    def task(status: Status) -> None:
        rate = step_rate.rate()
        status.add("step_rate_Hz", rate)
        status.add("steps", step_rate.steps)
        if lockstep:
            status.add("control_rate_Hz", expected_hz)
            status.summary(OK, f"{rate:.0f} steps per wall-clock second (lock-step: as fast as the graph goes)")
            return
        status.add("expected_rate_Hz", expected_hz)
        if step_rate.steps and rate < 0.9 * expected_hz:
            status.summary(WARN, f"{rate:.1f} steps/s, below the control rate {expected_hz:g} Hz")
        else:
            status.summary(OK, f"{rate:.1f} steps/s (control rate {expected_hz:g} Hz)")

    return task


class RejectionsTask:
    """A task: the dropped-input count, in all and per input (``rejected_<input>``).

    WARN while inputs were dropped in the last period.
    """

    def __init__(self, rejections):
        self.rejections = rejections
        self._seen = 0

    def __call__(self, status: Status) -> None:
        count = self.rejections.count
        new = count - self._seen
        self._seen = count
        status.add("rejected_inputs", count)
        status.add("rejected_last_period", new)
        # Per input, so that a monitor (and the fuzz test) can tell which topic was bad.
        for what, n in sorted(getattr(self.rejections, "by_input", {}).items()):
            status.add("rejected_" + what.replace(" ", "_").replace("-", "_"), n)
        if new:
            status.summary(WARN, f"{new} inputs dropped in the last period ({count} in all); last safe command held")
        else:
            status.summary(OK, f"no input dropped in the last period ({count} in all)")


class Diagnostics:
    """The node's ``diagnostics`` publisher and its tasks (see the module docstring)."""

    def __init__(self, node, *, lockstep: bool, period: float = 1.0):
        self.node = node
        self.period = period
        self.lockstep = lockstep
        fq = node.get_fully_qualified_name().lstrip("/")
        self.prefix = fq
        self.hardware_id = node.get_namespace().strip("/") or "dp"
        self.tasks: list[tuple[str, Callable[[Status], None]]] = []
        self.pub = node.create_publisher(DiagnosticArray, names.TOPIC_DIAGNOSTICS, contract.QOS_MONITOR)
        self._next_ns: int | None = None
        self._period_ns = round(period * 1e9)
        if not lockstep:
            node.create_timer(period, self.publish)

    def add(self, task: str, fill: Callable[[Status], None]) -> None:
        """Register ``fill(status)``, called once per period to fill the status ``<node>: <task>``."""
        self.tasks.append((task, fill))

    def tick(self, stamp_ns: int) -> None:
        """Lock-step: publish when the step stamp ``stamp_ns`` reaches the next whole period of sim time."""
        if self._next_ns is not None and stamp_ns < self._next_ns:
            return
        self._next_ns = (stamp_ns // self._period_ns + 1) * self._period_ns
        self.publish(contract.to_stamp(stamp_ns))

    def publish(self, stamp=None) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = stamp if stamp is not None else self.node.get_clock().now().to_msg()
        for task, fill in self.tasks:
            status = Status(f"{self.prefix}: {task}", self.hardware_id)
            try:
                fill(status)
            except Exception as exc:  # noqa: BLE001 - a diagnostics task must never take the node down
                status.summary(ERROR, f"diagnostics task failed: {exc!r}")
            msg.status.append(status.msg)
        self.pub.publish(msg)
