"""``dp-status [--namespace NS]``: a live terminal view of a running DP graph.

Refreshed a few times a second: per thruster the commanded and the measured
(applied) force as bars against the limits, health and effectiveness; for
the vehicle the pose and the set-point error, alpha and the allocation
method, the watchdog, the rejected inputs and the step rate, and the worst
diagnostics. ``--once`` prints one snapshot (``--json``: one JSON object)
and exits. Ctrl-C ends it cleanly. It says plainly when no graph is found.

Read-only: it subscribes (volatile views, no backlog replayed) and never
publishes. Limits come from the allocator's ``diagnostics``; until they
arrive (at most 1 s) the bars are scaled to the largest force seen.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import threading
import time
from collections import deque

from dp_graph.domain import discovery_defaults

discovery_defaults(os.environ)

from dp_graph import contract, names  # noqa: E402

PROG = "dp-status"
#: Seconds that leaving the graph may take after Ctrl-C before the view exits regardless.
CLOSE_TIMEOUT_S = 5.0
#: Nodes whose presence means a DP graph runs in the namespace.
GRAPH_NODES = (names.NODE_ALLOCATOR, names.NODE_SIM, names.NODE_CONTROLLER)


def bar(value: float, lower: float, upper: float, width: int = 11) -> str:
    """A force as a bar about zero: ``width`` cells for each side, full at the limit; ``!`` beyond."""
    if not math.isfinite(value):
        return " " * width + "?" + " " * width
    left = [" "] * width
    right = [" "] * width
    if value >= 0:
        cells = min(width, int(round(width * value / upper))) if upper > 0 else 0
        for i in range(cells):
            right[i] = "█"
        if value > upper * 1.0001:
            right[-1] = "!"
    else:
        cells = min(width, int(round(width * value / lower))) if lower < 0 else 0
        for i in range(cells):
            left[width - 1 - i] = "█"
        if value < lower * 1.0001:
            left[0] = "!"
    return "".join(left) + "|" + "".join(right)


class Monitor:
    """The ROS side: a node of its own in the namespace, spun in a background thread."""

    def __init__(self, namespace: str):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from dp_interfaces.msg import AllocationStatus, ControllerStatus, ThrusterCommand, ThrusterHealth

        self.rclpy = rclpy
        self.namespace = namespace
        self.context = Context()
        rclpy.init(context=self.context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node(f"dp_status_{os.getpid()}", namespace=namespace or None, context=self.context)
        self.lock = threading.Lock()
        self.latest: dict[str, object] = {}
        self.alloc_times: deque = deque(maxlen=200)
        self.limits: dict[str, tuple[float, float]] = {}
        self.diagnostics: dict[str, tuple[int, str]] = {}
        subs = {
            names.TOPIC_ALLOCATION: (AllocationStatus, contract.QOS_VIEW),
            names.TOPIC_SIM_FORCE: (ThrusterCommand, contract.QOS_VIEW),
            names.TOPIC_CONTROLLER_STATUS: (ControllerStatus, contract.QOS_VIEW),
            names.TOPIC_SIM_ODOM: (Odometry, contract.QOS_VIEW),
            names.TOPIC_SIM_HEALTH: (ThrusterHealth, contract.QOS_LATCHED),
            names.TOPIC_DIAGNOSTICS: (DiagnosticArray, contract.QOS_MONITOR),
        }
        for topic, (msg_type, qos) in subs.items():
            self.node.create_subscription(msg_type, topic, self._keeper(topic), qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - shutdown while spinning
            pass

    def _keeper(self, topic: str):
        def keep(msg) -> None:
            with self.lock:
                self.latest[topic] = msg
                if topic == names.TOPIC_ALLOCATION:
                    self.alloc_times.append(time.monotonic())
                elif topic == names.TOPIC_DIAGNOSTICS:
                    self._take_diagnostics(msg)

        return keep

    def _take_diagnostics(self, msg) -> None:
        for status in msg.status:
            level = status.level if isinstance(status.level, int) else int.from_bytes(status.level, "little")
            self.diagnostics[status.name] = (level, status.message)
            if ": thruster " in status.name:
                values = {kv.key: kv.value for kv in status.values}
                if "lower_limit_N" in values and "upper_limit_N" in values:
                    self.limits[status.name.rsplit(" ", 1)[1]] = (
                        float(values["lower_limit_N"]),
                        float(values["upper_limit_N"]),
                    )

    def graph_found(self) -> bool:
        ns = self.namespace or "/"
        return any(name in GRAPH_NODES and node_ns == ns for name, node_ns in self.node.get_node_names_and_namespaces())

    def has_data(self) -> bool:
        with self.lock:
            return all(
                t in self.latest for t in (names.TOPIC_ALLOCATION, names.TOPIC_SIM_ODOM, names.TOPIC_CONTROLLER_STATUS)
            )

    def limits_known(self) -> bool:
        with self.lock:
            alloc = self.latest.get(names.TOPIC_ALLOCATION)
            return alloc is not None and all(n in self.limits for n in alloc.names)

    def snapshot(self) -> dict:
        with self.lock:
            return build_snapshot(
                dict(self.latest), list(self.alloc_times), dict(self.limits), dict(self.diagnostics), self.namespace
            )

    def close(self, timeout: float = CLOSE_TIMEOUT_S) -> bool:
        """Stop spinning and leave the graph; False when that did not finish within ``timeout`` seconds.

        The ROS teardown runs in a thread of its own, so that a DDS shutdown that hangs (seen on a
        loaded host) cannot hold a Ctrl-C'd view open: the caller exits either way.
        """
        done = threading.Event()

        def teardown() -> None:
            self.executor.shutdown(timeout_sec=1.0)
            self.thread.join(timeout=max(0.0, timeout - 1.0))
            if not self.thread.is_alive():  # a node still in a spinning wait set is not destroyed under it
                self.node.destroy_node()
            if self.context.ok():
                self.rclpy.shutdown(context=self.context)
            done.set()

        threading.Thread(target=teardown, name="dp-status-close", daemon=True).start()
        return done.wait(timeout)


def build_snapshot(latest: dict, alloc_times: list, limits: dict, diagnostics: dict, namespace: str) -> dict:
    """Everything the view shows, as plain data (what ``--once --json`` prints)."""
    alloc = latest.get(names.TOPIC_ALLOCATION)
    force = latest.get(names.TOPIC_SIM_FORCE)
    ctrl = latest.get(names.TOPIC_CONTROLLER_STATUS)
    odom = latest.get(names.TOPIC_SIM_ODOM)
    health = latest.get(names.TOPIC_SIM_HEALTH)
    thruster_names = list(alloc.names) if alloc is not None else list(force.names) if force is not None else []
    applied = dict(zip(force.names, force.force)) if force is not None else {}
    physical = dict(zip(health.names, health.healthy)) if health is not None else {}
    seen = max([abs(v) for v in (list(alloc.force) if alloc is not None else []) + list(applied.values())] + [1.0])
    thrusters = []
    for i, name in enumerate(thruster_names):
        healthy = bool(alloc.healthy[i]) if alloc is not None else True
        effectiveness = list(getattr(alloc, "effectiveness", []) or [])
        lower, upper = limits.get(name, (-seen, seen))
        thrusters.append(
            {
                "name": name,
                "commanded_N": float(alloc.force[i]) if alloc is not None else math.nan,
                "measured_N": float(applied.get(name, math.nan)),
                "lower_N": lower,
                "upper_N": upper,
                "limits_known": name in limits,
                "in_allocation": healthy,
                "physically_working": bool(physical.get(name, True)),
                "effectiveness": float(effectiveness[i]) if i < len(effectiveness) else (1.0 if healthy else 0.0),
            }
        )
    now = time.monotonic()
    recent = [t for t in alloc_times if now - t <= 2.0]
    rate = (len(recent) - 1) / (recent[-1] - recent[0]) if len(recent) > 1 and recent[-1] > recent[0] else 0.0
    pose = None
    if odom is not None:
        q = odom.pose.pose.orientation
        psi = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        pose = {"n_m": odom.pose.pose.position.x, "e_m": odom.pose.pose.position.y, "psi_deg": math.degrees(psi)}
    setpoint = error = None
    if ctrl is not None:
        setpoint = {"n_m": ctrl.eta_ref[0], "e_m": ctrl.eta_ref[1], "psi_deg": math.degrees(ctrl.eta_ref[2])}
        error = {
            "surge_m": ctrl.e_p[0],
            "sway_m": ctrl.e_p[1],
            "yaw_deg": math.degrees(ctrl.e_p[2]),
            "distance_m": math.hypot(ctrl.e_p[0], ctrl.e_p[1]),
        }
    worst = max((level for level, _ in diagnostics.values()), default=0)
    problems = sorted((name, level, message) for name, (level, message) in diagnostics.items() if level)
    return {
        "namespace": namespace,
        "thrusters": thrusters,
        "pose": pose,
        "setpoint": setpoint,
        "error": error,
        "alpha": float(alloc.alpha) if alloc is not None else None,
        "method": (getattr(alloc, "method", "") or "scaled") if alloc is not None else None,
        "anti_windup": bool(alloc.anti_windup) if alloc is not None else None,
        "watchdog_tripped": bool(alloc.watchdog_tripped) if alloc is not None else None,
        "rejected_inputs": {
            "allocator": int(alloc.rejected_inputs) if alloc is not None else None,
            "controller": int(ctrl.rejected_inputs) if ctrl is not None else None,
        },
        "step_rate_Hz": rate,
        "diagnostics": {
            "worst": {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}.get(worst, str(worst)),
            "non_ok": [
                {"name": n, "level": {1: "WARN", 2: "ERROR", 3: "STALE"}.get(lv, str(lv)), "message": m}
                for n, lv, m in problems
            ],
        },
    }


def render(snap: dict, domain: str):
    """The view of a snapshot as a rich renderable."""
    from rich.console import Group
    from rich.table import Table
    from rich.text import Text

    where = f"namespace {snap['namespace']}" if snap["namespace"] else "no namespace"
    table = Table(title=f"DP graph on ROS_DOMAIN_ID={domain}, {where}", title_justify="left", expand=False)
    for col, kw in (
        ("thruster", {}),
        ("commanded (N)", {"justify": "right"}),
        ("", {}),
        ("measured (N)", {"justify": "right"}),
        ("", {}),
        ("limits (N)", {"justify": "right"}),
        ("health", {}),
        ("eff.", {"justify": "right"}),
    ):
        table.add_column(col, **kw)
    for th in snap["thrusters"]:
        ok = th["in_allocation"] and th["physically_working"]
        health = "ok" if ok else ("FAILED" if not th["physically_working"] else "OUT")
        style = "green" if ok else "bold red"
        lim = f"{th['lower_N']:.0f}..{th['upper_N']:.0f}" if th["limits_known"] else "?"
        table.add_row(
            th["name"],
            f"{th['commanded_N']:8.1f}",
            bar(th["commanded_N"], th["lower_N"], th["upper_N"]),
            f"{th['measured_N']:8.1f}",
            bar(th["measured_N"], th["lower_N"], th["upper_N"]),
            lim,
            Text(health, style=style),
            f"{th['effectiveness']:.2f}",
        )
    lines = []
    if snap["pose"]:
        p = snap["pose"]
        lines.append(f"pose       n {p['n_m']:8.3f} m   e {p['e_m']:8.3f} m   psi {p['psi_deg']:7.2f} deg")
    if snap["setpoint"] and snap["error"]:
        s, e = snap["setpoint"], snap["error"]
        lines.append(f"set-point  n {s['n_m']:8.3f} m   e {s['e_m']:8.3f} m   psi {s['psi_deg']:7.2f} deg")
        lines.append(
            f"error      surge {e['surge_m']:7.3f} m  sway {e['sway_m']:7.3f} m  yaw {e['yaw_deg']:6.2f} deg"
            f"  ({e['distance_m']:.3f} m)"
        )
    if snap["alpha"] is not None:
        lines.append(
            f"alpha {snap['alpha']:.3f}   method {snap['method']}   anti-windup {'on' if snap['anti_windup'] else 'off'}"
        )
        lines.append(
            f"watchdog {'TRIPPED' if snap['watchdog_tripped'] else 'ok'}   rejected inputs: allocator "
            f"{snap['rejected_inputs']['allocator']}, controller {snap['rejected_inputs']['controller']}"
            f"   step rate {snap['step_rate_Hz']:.1f} Hz"
        )
    diag = snap["diagnostics"]
    lines.append(
        f"diagnostics: {diag['worst']}"
        + "".join(f"\n  {d['level']:<5} {d['name']}: {d['message']}" for d in diag["non_ok"][:6])
    )
    return Group(table, Text("\n".join(lines)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description="Live terminal view of a running DP graph.")
    parser.add_argument(
        "--namespace", default="", metavar="NS", help="namespace of the graph (as given to dp-run --namespace)"
    )
    parser.add_argument("--rate", type=float, default=4.0, help="refreshes per second (default 4)")
    parser.add_argument("--once", action="store_true", help="print one snapshot and exit")
    parser.add_argument("--json", action="store_true", help="with --once: the snapshot as one JSON object")
    parser.add_argument(
        "--timeout", type=float, default=20.0, help="seconds to find the graph and its first messages (default 20)"
    )
    args = parser.parse_args(argv)
    if not (math.isfinite(args.rate) and 0.1 <= args.rate <= 30):
        parser.error(f"--rate must lie in 0.1..30 Hz, got {args.rate}")
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        parser.error(f"--timeout must be positive, got {args.timeout}")
    if args.json and not args.once:
        parser.error("--json goes with --once")
    try:
        namespace = names.namespace_of(args.namespace)
    except ValueError as exc:
        parser.error(f"--namespace: {exc}")
    domain = os.environ.get("ROS_DOMAIN_ID", "0")
    where = f"namespace {namespace}" if namespace else "no namespace"
    # Ctrl-C and SIGTERM stop the view even when its parent started it with SIGINT ignored (a
    # shell's background job), where Python would install no KeyboardInterrupt of its own.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    monitor = None
    code = 1
    try:
        monitor = Monitor(namespace)
        code = _show(monitor, args, domain, namespace, where)
    except KeyboardInterrupt:
        print(f"{PROG}: stopped", file=sys.stderr)
        code = 0
    finally:
        if monitor is not None and not monitor.close():
            print(f"{PROG}: leaving the DDS graph took over {CLOSE_TIMEOUT_S:g} s; exiting without it", file=sys.stderr)
            sys.stderr.flush()
            sys.stdout.flush()
            # The teardown thread may still hold the DDS participant, and the interpreter's own
            # exit would wait on it: the process ends here.
            os._exit(code)
    return code


def _show(monitor: Monitor, args: argparse.Namespace, domain: str, namespace: str, where: str) -> int:
    """Wait for the graph, then print one snapshot (``--once``) or the live view until Ctrl-C."""
    deadline = time.monotonic() + args.timeout
    while not (monitor.graph_found() and monitor.has_data()):
        if time.monotonic() > deadline:
            found = monitor.graph_found()
            print(
                f"{PROG}: no DP graph found on ROS_DOMAIN_ID={domain} ({where}) within {args.timeout:g} s: "
                + (
                    "its nodes are there but publish nothing (a lock-step run held, or not started?)"
                    if found
                    else "no allocator, vehicle_sim or motion_controller node. Start one, e.g. "
                    "dp-run SCENARIO --realtime --domain-id "
                    + domain
                    + (f" --namespace {namespace}" if namespace else "")
                ),
                file=sys.stderr,
            )
            return 3
        time.sleep(0.05)
    if args.once:
        # A few allocations for the step rate, and the limits (diagnostics come at 1 Hz).
        settle = time.monotonic() + 0.3
        limits_by = time.monotonic() + 1.5
        while time.monotonic() < settle or (not monitor.limits_known() and time.monotonic() < limits_by):
            time.sleep(0.05)
        snap = monitor.snapshot()
        if args.json:
            print(json.dumps(snap))
        else:
            from rich.console import Console

            Console().print(render(snap, domain))
        return 0
    from rich.console import Console
    from rich.live import Live

    console = Console()
    print(
        f"{PROG}: showing the DP graph on ROS_DOMAIN_ID={domain} ({where}); Ctrl-C to stop",
        file=sys.stderr,
        flush=True,
    )
    with Live(render(monitor.snapshot(), domain), console=console, refresh_per_second=args.rate, screen=False) as live:
        while True:
            time.sleep(1.0 / args.rate)
            live.update(render(monitor.snapshot(), domain))


if __name__ == "__main__":
    sys.exit(main())
