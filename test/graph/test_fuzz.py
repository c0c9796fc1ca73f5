"""Fuzzing a live real-time graph: hostile messages on every input topic and every service (issue 11, item 7).

One graph run, one derandomized hypothesis campaign (``fuzzing.py``), then:
no node died and dp-run runs on; no thruster was commanded or driven outside
its limits (and a failed one at exactly 0 N) at any time; every message the
oracle says must be rejected was counted in the node's diagnostics, per
input; every request that must be refused was; and the graph still takes a
set-point and drives the vehicle to it.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray

from dp_core.metrics import LIMIT_TOLERANCE
from dp_graph import contract
from . import fuzzing
from .helpers import REPO, alive, children_of, dp_run, wait_until, write_scenario

#: Hypothesis examples (bursts or requests) per topic and service, in two interleaved rounds;
#: bench section ``fuzz`` runs 10x.
EXAMPLES_PER_TARGET = 10
#: The nodes whose rejection counters the oracle checks, and every node process that must stay alive.
COUNTING_NODES = ("motion_controller", "allocator", "vehicle_sim", "fault_detector", "fault_manager")


class Watcher:
    """Raw subscriptions on the graph's outputs; messages the fuzzer sent itself are told apart by their bytes."""

    TOPICS = {"cmd": ("/dp/thruster_cmd", "ThrusterCommand"), "force": ("/dp/sim/thruster_force", "ThrusterCommand"),
              "allocation": ("/dp/allocation", "AllocationStatus"), "odom": ("/dp/sim/odom", "Odometry"),
              "diagnostics": ("/diagnostics", "DiagnosticArray"), "status": ("/dp/controller/status", "ControllerStatus")}

    def __init__(self, fuzzer: fuzzing.Fuzzer):
        from nav_msgs.msg import Odometry

        from dp_interfaces import msg as dp_msg

        self.fuzzer = fuzzer
        self.lock = threading.Lock()
        self.raw: dict[str, list] = {key: [] for key in self.TOPICS}
        known = {"Odometry": Odometry, "DiagnosticArray": DiagnosticArray}
        self.types = {key: known.get(t) or getattr(dp_msg, t) for key, (_, t) in self.TOPICS.items()}
        qos = contract.reliable_qos(1000, transient_local=False)
        for key, (topic, _) in self.TOPICS.items():
            fuzzer.node.create_subscription(self.types[key], topic, self._keeper(key), qos, raw=True)

    def _keeper(self, key):
        def keep(data: bytes) -> None:
            with self.lock:
                self.raw[key].append((time.monotonic(), data))
        return keep

    def graph_messages(self, key: str, start: int = 0) -> list:
        """``(arrival, msg)`` of every message on ``key`` not sent by the fuzzer."""
        from rclpy.serialization import deserialize_message

        with self.lock:
            items = list(self.raw[key][start:])
        return [(t, deserialize_message(d, self.types[key])) for t, d in items if d not in self.fuzzer.sent_bytes]

    def count(self, key: str) -> int:
        with self.lock:
            return len(self.raw[key])


def rejection_counts(watcher: Watcher) -> dict:
    """The latest ``rejected_<input>`` values of every node's 'rejected inputs' status (the graph's, not ours)."""
    out = {}
    for _, array in watcher.graph_messages("diagnostics", max(0, watcher.count("diagnostics") - 200)):
        for status in array.status:
            node, _, task = status.name.partition(": ")
            if task == "rejected inputs":
                out[node] = {kv.key[len("rejected_"):]: int(kv.value) for kv in status.values if kv.key.startswith("rejected_")}
    return out


def limit_violations(watcher: Watcher, fuzzer: fuzzing.Fuzzer) -> tuple[list[str], dict]:
    """Every graph message that commands or applies a force outside [L, U], or a failed thruster off 0 N."""
    bad, seen = [], {}
    for key in ("cmd", "force", "allocation"):
        msgs = watcher.graph_messages(key)
        seen[key] = len(msgs)
        for t, msg in msgs:
            forces = list(msg.force)
            if len(forces) != 4 or list(msg.names) != fuzzing.NAMES:
                bad.append(f"{key}: {len(forces)} forces, names {list(msg.names)[:5]}")
                continue
            for i, (f, (lo, hi)) in enumerate(zip(forces, fuzzing.LIMITS)):
                # The project's own rule (dp_core.metrics, thrust_limit_violations): alpha f rounds
                # to a few 1e-14 N past a limit, which no drive can tell from the limit.
                if not (math.isfinite(f) and lo - LIMIT_TOLERANCE <= f <= hi + LIMIT_TOLERANCE):
                    bad.append(f"{key}: thruster {i} at {f} N, outside [{lo}, {hi}]")
            if key == "allocation":
                for i, e in enumerate(msg.effectiveness):
                    if e == 0.0 and forces[i] != 0.0:
                        bad.append(f"allocation: thruster {i} removed (accommodated) but commanded {forces[i]} N")
            if key == "force":
                # Physically failed (kind failed): exactly 0 N, judged from 0.15 s after the reply
                # (the step after it, with delivery) until the next change of that thruster.
                for i in range(4):
                    last = None
                    for when, index, kind in fuzzer.sim_faults:
                        if index == i and when < t:
                            last = (when, kind)
                    if last is not None and last[1] == "failed" and t - last[0] > 0.15 and forces[i] != 0.0:
                        bad.append(f"force: thruster {i} physically failed but gives {forces[i]} N")
    return bad, seen


def test_fuzz_every_input_of_a_live_graph(tmp_path, procs, domain_id):
    t0_ns = time.time_ns()
    scenario = write_scenario(tmp_path / "fuzz.yaml", duration=300.0,
                              setpoints=[{"t": 0.0, "n": 1.0, "e": -1.0, "psi_deg": 10.0}])
    run = dp_run(procs, scenario, tmp_path / "out", domain_id, "--realtime")
    # dp-run has no real-time fault detection (a realtime run with fault_detection: true never
    # matches: the simulator only listens to the detector in lock-step); the detector runs beside it.
    detector = procs.start([sys.executable, "-m", "dp_control.fault_detector", "--ros-args",
                            "-p", "lockstep:=false", "-p", f"vehicle_file:={REPO / 'config' / 'vehicle.yaml'}"],
                           env=dict(os.environ, ROS_DOMAIN_ID=str(domain_id)), stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
    fuzzer = fuzzing.Fuzzer(domain_id, t0_ns)
    watcher = Watcher(fuzzer)
    try:
        wait_until(lambda: watcher.count("status") > 20 or run.poll() is not None, 60, "the graph to run")
        print(f"graph up after {(time.time_ns() - t0_ns) / 1e9:.1f} s")
        assert run.poll() is None, run.communicate()[1]
        wait_until(lambda: set(COUNTING_NODES) <= set(rejection_counts(watcher)), 10, "every node's rejected-inputs status")
        nodes = procs.track_children(run) + [detector.pid]
        assert len(nodes) >= 8, f"expected every node process of the graph, found {len(nodes)}"
        baseline = rejection_counts(watcher)
        print(f"baseline after {(time.time_ns() - t0_ns) / 1e9:.1f} s: {baseline}")

        started = time.monotonic()
        fuzzer.campaign(EXAMPLES_PER_TARGET, lambda: run.poll() is None and all(alive(pid) for pid in nodes), rounds=2)
        fuzz_s = time.monotonic() - started
        print(f"fuzz: {fuzzer.messages} messages and {fuzzer.requests} requests in {fuzz_s:.1f} s; "
              f"sent {fuzzer.sent}; requests {fuzzer.calls}")

        # No node died, and dp-run still runs.
        dead = [pid for pid in nodes if not alive(pid)]
        assert not dead and run.poll() is None, f"node processes died under fuzzing: {dead}; dp-run exit {run.poll()}"

        # Every rejection counted, per node and input.
        def deficits():
            now = rejection_counts(watcher)
            out = {}
            for (node, what), expected in fuzzer.expected.items():
                got = now.get(node, {}).get(what, 0) - baseline.get(node, {}).get(what, 0)
                if got < expected:
                    out[(node, what)] = (got, expected)
            return out

        try:
            wait_until(lambda: not deficits(), 30, "the rejection counters to reach what the oracle expects")
        except AssertionError:
            raise AssertionError(f"rejections counted < rejections required: {deficits()}") from None
        now = rejection_counts(watcher)
        print("rejections (node, input): counted / required:", {
            f"{node}/{what}": f"{now[node].get(what, 0) - baseline.get(node, {}).get(what, 0)}/{n}"
            for (node, what), n in sorted(fuzzer.expected.items())})
        print(f"replayed stamps skipped (not counted): {fuzzer.ignored_replayed}; "
              f"requests refused as required: {fuzzer.refused_as_required}/{fuzzer.must_refuse}; "
              f"run_until requests queued unanswered behind the run: {fuzzer.unanswered}")
        assert sum(fuzzer.expected.values()) > 50, fuzzer.expected
        assert not fuzzer.failures, fuzzer.failures[:5]
        assert fuzzer.must_refuse > 10 and fuzzer.refused_as_required == fuzzer.must_refuse

        # The graph still answers a set-point: restore every thruster, then go 2 m from where it is.
        for name in fuzzing.NAMES:
            for srv in ("srv_sim_failure", "srv_fault"):
                restore = {"thruster": name, "failed": False, "kind": "", "efficiency": 0.0, "stuck_force": 0.0,
                           "use_stuck_force": False, "effective_step": 0, "source": "test_fuzz"}
                assert fuzzer.send_service(srv, restore), (srv, name, fuzzer.failures)
        odom_mark = watcher.count("odom")
        wait_until(lambda: watcher.graph_messages("odom", odom_mark), 5, "the vehicle's odometry")
        here = watcher.graph_messages("odom", odom_mark)[-1][1].pose.pose.position
        goal = (here.x + 1.5, here.y - 1.0)
        setpoint = fuzzing.TARGETS["setpoint"]
        status_mark = watcher.count("status")
        fuzzer.send_burst("setpoint", False, [{"frame": "ned", "stamp": "now", "n": goal[0], "e": goal[1],
                                               "q": (0.0, 0.0, 0.0, 1.0)}])
        assert setpoint.topic == "/dp/setpoint"
        wait_until(lambda: any(abs(m.eta_ref[0] - goal[0]) < 1e-9 and abs(m.eta_ref[1] - goal[1]) < 1e-9
                               for _, m in watcher.graph_messages("status", status_mark)), 5, "the controller to take the set-point")

        def distance():
            msgs = watcher.graph_messages("odom", watcher.count("odom") - 3)
            p = msgs[-1][1].pose.pose.position if msgs else here
            return math.hypot(p.x - goal[0], p.y - goal[1])

        start_distance = math.hypot(here.x - goal[0], here.y - goal[1])
        wait_until(lambda: distance() < 0.5 * start_distance, 20, "the vehicle to close half the distance to the set-point")

        print(f"set-point answered {time.monotonic() - started:.1f} s after the campaign began")
        bad, seen = limit_violations(watcher, fuzzer)
        assert seen["cmd"] > 100 and seen["force"] > 100 and seen["allocation"] > 100, seen
        assert not bad, f"{len(bad)} limit violations, e.g. {bad[:5]}"
        dead = [pid for pid in nodes if not alive(pid)]
        assert not dead and run.poll() is None, f"node processes died: {dead}; dp-run exit {run.poll()}"
        assert children_of(run.pid), "dp-run has no nodes left"
    finally:
        fuzzer.close()
