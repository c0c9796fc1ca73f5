"""``dp-setpoint --wait``: a ``dp/goto`` goal, followed with a progress bar until it ends.

The bar is the distance covered since the first feedback, against the distance
then; the line also gives the heading error and the time since the goal was
accepted (the controller's clock). On a terminal the line is redrawn in place;
otherwise one line per second is printed, for logs. Ctrl-C, or ``--timeout``,
stops the waiting only: the goal goes on (a cancel would make the vessel hold
where it is, which is a command, not the end of a watch).
"""

from __future__ import annotations

import math
import sys
import time

from rclpy.action import ActionClient

from dp_graph import ros
from dp_interfaces.action import GoTo

BAR_WIDTH = 30
#: Not on a terminal: at most one feedback line per this many seconds.
LOG_PERIOD = 1.0


def progress_line(distance: float, start: float, heading_error: float, elapsed: float) -> str:
    """``[#####.....]  42 %  3.21 m to go  heading -1.2 deg  t 12.3 s``."""
    done = 1.0 if start <= 0.0 else max(0.0, min(1.0, 1.0 - distance / start))
    filled = round(BAR_WIDTH * done)
    return (
        f"[{'#' * filled}{'.' * (BAR_WIDTH - filled)}] {100 * done:3.0f} %  {distance:7.2f} m to go  "
        f"heading {math.degrees(heading_error):+6.1f} deg  t {elapsed:6.1f} s"
    )


class _Printer:
    def __init__(self, stream):
        self.stream = stream
        self.tty = stream.isatty()
        self.start: float | None = None
        self.last_print = -math.inf

    def feedback(self, fb) -> None:
        if self.start is None:
            self.start = fb.distance
        line = progress_line(fb.distance, self.start, fb.heading_error, fb.elapsed)
        if self.tty:
            self.stream.write("\r" + line)
            self.stream.flush()
        elif time.monotonic() - self.last_print >= LOG_PERIOD:
            self.last_print = time.monotonic()
            print(line, file=self.stream, flush=True)

    def end(self) -> None:
        if self.tty and self.start is not None:
            self.stream.write("\n")


def wait_for_goal(session, args) -> int:
    """Send the goal of ``args`` (n, e, psi_deg, tolerances, timeout) and follow it; the exit code."""
    deadline = time.monotonic() + args.timeout
    client = ActionClient(session.node, GoTo, ros.ACTION_GOTO)
    name = session.node.resolve_topic_name(ros.ACTION_GOTO)
    if not session.wait(client.server_is_ready, args.timeout):
        print(f"dp-setpoint: no action server {name} on {session.where()} within {args.timeout:g} s", file=sys.stderr)
        return 3
    goal = GoTo.Goal(
        n=args.n,
        e=args.e,
        psi=math.radians(args.psi_deg),
        position_tolerance=args.position_tolerance,
        heading_tolerance=math.radians(args.heading_tolerance),
        settle_time=args.settle_time,
    )
    goal.header.frame_id = ros.WORLD_FRAME
    goal.header.stamp = session.node.get_clock().now().to_msg()
    printer = _Printer(sys.stdout)
    sent = ros.on_executor(
        session.executor, lambda: client.send_goal_async(goal, feedback_callback=lambda m: printer.feedback(m.feedback))
    )
    if not session.wait(sent.done, max(0.0, deadline - time.monotonic())) or not sent.result().accepted:
        print(f"dp-setpoint: {name} did not accept the goal within {args.timeout:g} s", file=sys.stderr)
        return 1
    handle = sent.result()
    result = ros.on_executor(session.executor, handle.get_result_async)
    try:
        finished = session.wait(result.done, max(0.0, deadline - time.monotonic()))
    except KeyboardInterrupt:
        printer.end()
        print("dp-setpoint: stopped waiting; the goal goes on", file=sys.stderr)
        return 130
    printer.end()
    if not finished:
        print(f"dp-setpoint: not reached within {args.timeout:g} s; the goal goes on (see dp-status)", file=sys.stderr)
        return 1
    outcome = result.result().result  # the task's result: the action's GetResult response
    summary = (
        f"distance {outcome.distance:.2f} m, heading error {math.degrees(outcome.heading_error):+.1f} deg, "
        f"after {outcome.elapsed:.1f} s"
    )
    if outcome.reached:
        print(f"set-point n={args.n} m e={args.e} m psi={args.psi_deg} deg reached: {summary}")
        return 0
    # A goal refused at once (the geofence, a bad value) has no motion to sum up.
    print(
        f"dp-setpoint: not reached: {outcome.reason}" + (f" ({summary})" if outcome.elapsed > 0 else ""),
        file=sys.stderr,
    )
    return 1
