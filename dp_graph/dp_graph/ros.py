"""Shared plumbing of the nodes: environment, parameters, bad input, main(); and the contract.

``from dp_graph import ros`` gives the node plumbing and, re-exported, every
name of :mod:`dp_graph.contract` (topic and service names, QoS, conversions),
so a node needs one import.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from dp_graph.domain import discovery_defaults

# DDS must stay on loopback unless told otherwise; our entry points default to it (and to the
# project's DDS profile) before rclpy is imported, and a caller may still override either.
discovery_defaults(os.environ)

import rclpy  # noqa: E402
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor  # noqa: E402
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks  # noqa: E402
from rclpy.exceptions import InvalidParameterValueException, ParameterException  # noqa: E402

from dp_core.config import DEFAULT_CONTROLLER, DEFAULT_VEHICLE  # noqa: E402
from dp_graph.contract import *  # noqa: E402,F401,F403 - the contract, re-exported for the nodes
from dp_graph.contract import stamp_ns, to_stamp  # noqa: E402,F401
from dp_graph.names import *  # noqa: E402,F401,F403 - the names, re-exported for the nodes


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
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)
            ]
    try:
        value = node.declare_parameter(name, default, descriptor).value
    except (InvalidParameterValueException, ParameterException) as exc:
        raise ParameterRangeError(f"parameter '{name}' of node '{node.get_name()}': {exc}") from None
    if low is not None and not (low <= value <= high):
        # rclpy enforces ranges on set_parameters, and on overrides at declare time
        # in recent releases; this keeps the contract whatever the release does.
        raise ParameterRangeError(
            f"parameter '{name}' of node '{node.get_name()}' = {value} is outside [{low}, {high}]"
        )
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
        out["vehicle_file"] = declare(
            node, "vehicle_file", str(DEFAULT_VEHICLE), "vehicle YAML (model, thrusters, allocation weights)"
        )
    if rate:
        out["control_rate"] = declare(
            node, "control_rate", 20.0, "control step rate (Hz); t_k = k / control_rate", low=0.1, high=1000.0
        )
    if lockstep:
        out["lockstep"] = declare(
            node,
            "lockstep",
            True,
            "true: the simulator owns time and steps wait for each other; false: wall-clock timers",
        )
    return out


def controller_file_parameter(node) -> str:
    return declare(node, "controller_file", str(DEFAULT_CONTROLLER), "controller YAML (Table 1 gains, or auto: true)")


# ---------------------------------------------------------------- bad input


@dataclass
class Rejections:
    """Counts dropped inputs, in all and per input (``what``), and warns, throttled, naming the latest reason."""

    node: object
    count: int = 0
    by_input: dict = field(default_factory=dict)

    def reject(self, what: str, reason: object) -> None:
        self.count += 1
        self.by_input[what] = self.by_input.get(what, 0) + 1
        self.node.get_logger().warning(
            f"dropped {what}: {reason} ({self.count} dropped so far); keeping the last safe command",
            throttle_duration_sec=2.0,
        )


# ---------------------------------------------------------------- restarts


class History:
    """Real time: tells a message replayed from before this node started from a fresh one.

    The per-step topics are transient-local (depth 1000, for lock-step and late
    joiners), so a node restarted in a real-time run (``dp-run --respawn``)
    that subscribed transient-local would be handed up to 1000 old messages at
    once; acting on them would put a burst of stale commands into the graph.
    The control nodes subscribe volatile in real time (``control_input_qos``, ``step_input_qos``), so
    this is a guard for any subscriber that does not. A message stamped more than ``horizon`` s
    before the node started, and no older than the history can reach back
    (``depth`` messages at ``rate``, and 10 s), is from that history and is
    skipped (not a bad input: it is not counted); anything else is judged as
    before. In lock-step the stamps are sim time and every message counts:
    nothing is skipped.
    """

    def __init__(self, node, lockstep: bool, horizon: float, rate: float, depth: int = 1000):
        self.node = node
        self.lockstep = lockstep
        self.cutoff_ns = node.get_clock().now().nanoseconds - round(horizon * 1e9)
        self.oldest_ns = self.cutoff_ns - round((depth / rate + 10.0) * 1e9)
        self.skipped = 0

    def replayed(self, stamp) -> bool:
        if self.lockstep or not self.oldest_ns <= stamp_ns(stamp) < self.cutoff_ns:
            return False
        self.skipped += 1
        if self.skipped == 1:
            self.node.get_logger().info("skipping messages from before this node started (replayed history)")
        return True


# ---------------------------------------------------------------- clients on a spinning executor


def on_executor(executor, call):
    """Run ``call()``, which returns an rclpy Future, on ``executor``'s own thread; a Future of its result.

    rclpy's ActionClient sends a request and only then registers the future that its answer
    completes (``send_goal_async``, ``get_result_async``, ``cancel_goal_async``): called from
    another thread than the one spinning, the answer can be taken in between and dropped as
    unexpected, and the future never completes (seen under load). On the executor's thread the
    two cannot interleave. ``create_task`` is thread-safe and wakes the executor.
    """

    async def run():
        return await call()

    return executor.create_task(run)


class WithoutDefaultEventHandlers:
    """Node mixin: publishers and subscriptions made without rclpy's default QoS-event handlers.

    For the nodes on the SingleThreadedExecutor (``coroutines``). rclpy gives every
    publisher and subscription two event handlers by default (incompatible QoS,
    incompatible type) that only log a warning. The SingleThreadedExecutor puts
    every handler into its wait set, in Python, each time it wakes: in the
    lock-step simulator, woken at least once a step, they cost about a sixth of
    its CPU. The other end of an incompatible match still warns, with its own
    handlers; handlers a caller asks for (``event_callbacks``) are kept.
    """

    def create_publisher(self, *args, **kwargs):
        kwargs.setdefault("event_callbacks", PublisherEventCallbacks(use_default_callbacks=False))
        return super().create_publisher(*args, **kwargs)

    def create_subscription(self, *args, **kwargs):
        kwargs.setdefault("event_callbacks", SubscriptionEventCallbacks(use_default_callbacks=False))
        return super().create_subscription(*args, **kwargs)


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


def spin(executor, loop: str, batched: bool = False) -> None:
    """Process work until the context shuts down (Ctrl-C, SIGTERM).

    ``batched`` (``events`` only): let the EventsExecutor run every ready event
    in C++ (``spin_until_future_complete`` on a future that never completes,
    back in Python every 0.5 s) instead of one event per ``spin_once``. The
    recorder alone at 3000 msg/s: 27 -> 20 µs of interpreter CPU per message
    (one run each at load ~10; bench/README.md).
    """
    if loop == "events" and batched:
        from rclpy.task import Future

        never = Future()
        while rclpy.ok():
            executor.spin_until_future_complete(never, timeout_sec=0.5)
    elif loop == "events":
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.5)
    else:
        executor.spin()


def main(
    node_factory: Callable[[], object],
    argv: list[str] | None = None,
    *,
    loop: str = "single",
    coroutines: bool = False,
    batched: bool = False,
) -> int:
    """Run one node until Ctrl-C or SIGTERM; exit 2 on a bad parameter or config at start.

    ``loop`` is the node's executor loop; ``DP_EXECUTOR`` overrides it, except
    for nodes with ``async def`` service callbacks (``coroutines``), which only
    the SingleThreadedExecutor runs. rclpy's own signal handlers are kept:
    they wake the executor's wait, which a plain Python handler cannot do while
    rcl_wait blocks. ``batched``: see ``spin``.
    """
    argv = sys.argv if argv is None else argv
    if not coroutines:
        loop = os.environ.get("DP_EXECUTOR", loop)
    if loop not in LOOPS:
        print(f"DP_EXECUTOR must be one of {', '.join(LOOPS)}, got {loop!r}", file=sys.stderr)
        return 2
    if rclpy.ok():
        # A warm spare (dp_bringup.spare) initialised the context with these arguments ahead of
        # time, without signal handlers so that it could wait on stdin: ours from now on.
        rclpy.signals.install_signal_handlers(rclpy.signals.SignalHandlerOptions.ALL)
    else:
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
            spin(executor, loop, batched)
        except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
            pass
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
