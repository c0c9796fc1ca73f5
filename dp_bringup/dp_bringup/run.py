"""``dp-run SCENARIO.yaml [--out DIR] [--realtime] [--namespace NS] [--nodes A,B,.. [--no-timeline]]``: a scenario through the node graph, recorded.

Every node runs as its own OS process on a fresh ``ROS_DOMAIN_ID`` (unless
one is given) with loopback-only discovery, in namespace ``NS`` if given
(every name but ``/clock`` is relative). The runner waits until every node,
topic and service is matched, plays the scenario's timeline, stops every
process, and writes ``DIR/summary.json`` from the recorded bag.

Lock-step (default): the simulator's clock is held at each event's step
(``dp/sim/run_until``) while the event is applied, so set-points and faults
act at exactly the step the reference simulation applies them. Real time:
the simulator steps on the wall clock from the moment the runner asks it to
run to the final step, and stops there (exactly ``duration * control_rate``
steps).

Across hosts (real time only): ``--nodes`` starts only the named nodes here;
the rest run under a ``dp-run`` on another host of the same domain. Exactly one
of them plays the timeline (set-points, faults, the simulator's start): the
one without ``--no-timeline``. It waits until the whole graph, wherever its
nodes run, is matched, as a single-host run does. A ``--no-timeline`` host
waits for its own nodes, follows the run on ``dp/sim/odom`` and ends after the
final step (or on SIGINT/SIGTERM); see :meth:`Runner.follow`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import yaml  # noqa: E402

from dp_bringup.processes import ProcessGroup  # noqa: E402
from dp_core.config import Scenario, load_scenario  # noqa: E402
from dp_core.errors import ConfigError  # noqa: E402
from dp_core.fdi import DetectorParams  # noqa: E402
from dp_core.metrics import summary as metric_summary  # noqa: E402
from dp_graph import (
    contract,  # noqa: E402
    names,  # noqa: E402
)
from dp_graph.domain import fresh_domain_id, ros_env  # noqa: E402

#: name -> module of every process of the graph, in start order. The
#: controller side is dp_control's: dp-run launches it (an exec dependency,
#: as a bringup package has), it imports nothing from it.
NODES = {
    names.NODE_RECORDER: "dp_bringup.recorder",
    names.NODE_SIM: "dp_sim.vehicle_sim",
    names.NODE_NAVIGATION: "dp_control.navigation",
    names.NODE_CONTROLLER: "dp_control.motion_controller",
    names.NODE_ALLOCATOR: "dp_control.allocator",
    names.NODE_FAULT_MANAGER: "dp_control.fault_manager",
}
#: Started only when the scenario says ``fault_detection: true``.
DETECTOR = (names.NODE_DETECTOR, "dp_control.fault_detector")
#: dp-run's exit code when the run completed but the fault detector died during it.
EXIT_DETECTOR_DIED = 6


def nodes_for(scenario: Scenario) -> dict:
    return NODES | ({DETECTOR[0]: DETECTOR[1]} if scenario.fault_detection else {})


def connections_for(scenario: Scenario, realtime: bool = False) -> dict:
    """What dp-run waits to see matched: the contract's connections, and the detector's when it runs.

    In real time there is no ``/clock``, and the simulator does not listen to the
    detector's status (it gates only lock-step runs).
    """
    out = {t: (p, list(s)) for t, (p, s) in names.CONNECTIONS.items() if not (realtime and t == names.CLOCK)}
    if scenario.fault_detection:
        for topic, (pub, subs) in names.DETECTOR_CONNECTIONS.items():
            if realtime and topic == names.TOPIC_FDI_STATUS:
                subs = [s for s in subs if s != names.NODE_SIM]
            if topic in out:
                out[topic][1].extend(subs)
            else:
                out[topic] = (pub, list(subs))
    return out


#: ``--respawn``: the nodes restarted when they die, and the topic whose flow says one is back.
#: Not the simulator: it stands in for the vessel and its drives, whose state no restart
#: can give back. Not the recorder: the bag is the run's record, and a second writer
#: would start a second bag. Navigation is: in real time it subscribes volatile
#: (``contract.QOS_CONTROL_LIVE``), so a replacement forwards only fresh odometry, never
#: the simulator's transient-local history (which it forwards undecoded, unchecked).
RESPAWNED = {
    names.NODE_NAVIGATION: names.TOPIC_NAV_ODOM,
    names.NODE_ALLOCATOR: names.TOPIC_ALLOCATION,
    names.NODE_CONTROLLER: names.TOPIC_TAU_UC,
    names.NODE_FAULT_MANAGER: names.TOPIC_HEALTH,
    names.NODE_DETECTOR: names.TOPIC_FDI_STATUS,
    names.NODE_VISUALIZER: names.TOPIC_VISUALIZATION,
}
#: ``--respawn``: the nodes whose output is per step: the gap between the stamps of the dead
#: process's last output and the new one's first is the outage (``gap_s``), recorded.
PER_STEP_OUTPUT = (names.NODE_NAVIGATION, names.NODE_ALLOCATOR, names.NODE_CONTROLLER, names.NODE_DETECTOR)
#: ``--respawn``: restarts per node and run; one more death ends the run (exit 3): a node
#: that keeps dying is a fault to look at, not to hide.
MAX_RESPAWNS = 5
#: ``--respawn``: a restarted controller that has not acknowledged the restored set-point
#: after this long gets it again (the first may have gone out before our writer matched it).
SETPOINT_RESEND_S = 0.25
#: ``--respawn``: a service request whose server restarted while it was in flight goes out
#: again this often until a reply says yes (``Runner.call``).
CALL_RESEND_S = 1.0


#: Started only when markers are asked for (``--viz-rate``; real time by default).
VISUALIZER = (names.NODE_VISUALIZER, "dp_bringup.visualizer")
#: ``--nodes``: every name it accepts.
NODE_NAMES = (*NODES, DETECTOR[0], VISUALIZER[0])
#: ``--no-timeline``: how long after the simulator's final step the host keeps its nodes up,
#: so that a recorder on another host still gets the last messages (reliable resends).
LINGER_S = 3.0
#: ``--no-timeline``: with the simulator on another host, the final step counts as reached
#: this long after the scenario's duration has passed since its first step was seen here
#: (odometry lost to a partition would otherwise keep the count short for ever).
FOLLOW_SLACK_S = 2.0
#: Markers per second in real time unless --viz-rate says otherwise; lock-step: none.
DEFAULT_VIZ_RATE = 5.0
#: Lock-step runs go to the next event in chunks of at most this many steps ...
RUN_CHUNK_STEPS = 200
#: ... each started only once the recorder is at most this many steps behind:
#: together well inside the step topics' publisher depth (contract.QOS_STEP).
RECORDER_MAX_LAG = 400
assert RUN_CHUNK_STEPS + RECORDER_MAX_LAG < contract.QOS_STEP.depth


class RunError(RuntimeError):
    """The run could not complete; ``exit_code`` says why (3: a node died, 4: a time-out)."""

    def __init__(self, message: str, exit_code: int = 3):
        super().__init__(message)
        self.exit_code = exit_code


def node_parameters(scenario: Scenario, bag: Path, realtime: bool, namespace: str = "", viz_rate: float = 0.0) -> dict:
    """The ROS parameters file of a run: everything the nodes need from the scenario.

    Keyed ``/**`` and ``/**/<node>``, so the file applies to the nodes in any namespace.
    """
    thrusters = scenario.vehicle.thrusters
    run_info = {
        "scenario": scenario.name,
        "source": scenario.source,
        "control_rate": scenario.control_rate,
        "duration": scenario.duration,
        "anti_windup": scenario.anti_windup,
        "allocation": scenario.vehicle.method,
        "names": list(thrusters.names),
        "lower": thrusters.L.tolist(),
        "upper": thrusters.U.tolist(),
        "B": thrusters.B.ravel().tolist(),
        "positions": [list(t.position) for t in thrusters.thrusters],
        "directions": [list(t.direction) for t in thrusters.thrusters],
        "setpoints": [{"t": s.t, "eta": list(s.eta)} for s in scenario.setpoints],
        "faults": [
            {
                "t": f.t,
                "thruster": f.thruster,
                "accommodate": f.accommodate,
                "failed": f.failed,
                "kind": f.kind,
                "force": f.force,
                "efficiency": f.efficiency,
            }
            for f in scenario.faults
        ],
        "fault_detection": scenario.fault_detection,
        "feedback": {
            "present": scenario.feedback.present,
            "noise_std": scenario.feedback.noise_std,
            "seed": scenario.feedback.seed,
        },
        "mode": "realtime" if realtime else "lockstep",
        "open_loop": scenario.open_loop is not None,
        "namespace": namespace,
        "current": {"speed": scenario.current.speed, "direction_deg": scenario.degrees["current.direction_deg"]},
    }
    common = {
        "vehicle_file": str(scenario.vehicle.source),
        "control_rate": scenario.control_rate,
        "lockstep": not realtime,
    }
    current = {"speed": scenario.current.speed, "direction_deg": scenario.degrees["current.direction_deg"]}
    return {
        "/**": {"ros__parameters": common},
        "/**/vehicle_sim": {
            "ros__parameters": {
                "sim_substeps": scenario.sim_substeps,
                "current": dict(current),
                "initial": {
                    "n": scenario.initial[0],
                    "e": scenario.initial[1],
                    "psi_deg": scenario.degrees["initial.psi_deg"],
                },
                "duration": 0.0 if realtime else scenario.duration,
                "feedback": {
                    "present": "true" if scenario.feedback.present else "false",
                    "noise_std": scenario.feedback.noise_std,
                    "seed": scenario.feedback.seed,
                },
                "detector_gate": scenario.fault_detection and not realtime,
                "detector_delay": DetectorParams().delay_steps,
                **(
                    {"wind": {"speed": scenario.wind.speed, "direction_deg": scenario.degrees["wind.direction_deg"]}}
                    if scenario.wind is not None
                    else {}
                ),
                "autostart": False,
            }
        },
        "/**/fault_detector": {
            "ros__parameters": {"feedback_present": "true" if scenario.feedback.present else "false"}
        },
        "/**/motion_controller": {
            "ros__parameters": {
                "controller_file": str(scenario.controller.source),
                "stop_time": 0.0 if realtime else scenario.duration,
                **({"open_loop": scenario.open_loop.arrays()} if scenario.open_loop is not None else {}),
            }
        },
        "/**/allocator": {"ros__parameters": {"anti_windup": scenario.anti_windup, "method": scenario.vehicle.method}},
        "/**/recorder": {
            "ros__parameters": {
                "output": str(bag),
                "run_info": json.dumps(run_info),
                "fault_detection": scenario.fault_detection,
            }
        },
        "/**/visualizer": {"ros__parameters": {"rate": float(viz_rate), "current": dict(current)}},
    }


class Progress:
    """A one-line progress bar on stderr: sim time / duration and the real-time factor."""

    def __init__(self, duration: float, enabled: bool):
        self.duration = duration
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self.start = time.monotonic()
        self._last_print = -1.0
        self._last_decile = -1

    def show(self, sim_time: float, final: bool = False) -> None:
        if not self.enabled:
            return
        wall = time.monotonic() - self.start
        frac = min(1.0, sim_time / self.duration) if self.duration > 0 else 1.0
        rtf = sim_time / wall if wall > 0 else 0.0
        bar = "#" * int(30 * frac)
        line = f"[{bar:<30}] {sim_time:7.2f}/{self.duration:.2f} s  x{rtf:5.1f} real time"
        if self.tty:
            if final or wall - self._last_print > 0.1:
                sys.stderr.write("\r" + line + ("\n" if final else ""))
                sys.stderr.flush()
                self._last_print = wall
        elif final or int(frac * 10) > self._last_decile:
            self._last_decile = int(frac * 10)
            print(line, file=sys.stderr, flush=True)


class Runner:
    def __init__(
        self,
        scenario: Scenario,
        out: Path,
        domain_id: int,
        realtime: bool,
        progress: bool,
        timeout: float,
        extra_parameters: dict | None = None,
        namespace: str = "",
        viz_rate: float | None = None,
        respawn: bool = False,
        warm_spares: bool = True,
        nodes: frozenset[str] | None = None,
        timeline: bool = True,
    ):
        self.scenario = scenario
        #: ``--nodes``: the nodes started on this host (None: the whole graph).
        self.local_nodes = nodes
        #: False (``--no-timeline``): another host's dp-run plays set-points, faults and the start.
        self.timeline = timeline
        self.respawn = respawn
        #: ``--respawn``: a dead node is replaced by its warm spare (``dp_bringup.spare``), not a new process.
        self.warm_spares = respawn and warm_spares
        self.spares: dict = {}  # node -> (its waiting spare, offset of its log at the spare's start)
        #: ``--respawn``: one entry per restart (node, exit code, times from the start of the run, s).
        self.restarts: list[dict] = []
        self._started = time.monotonic()
        self._args: list[str] = []
        self._modules: dict[str, str] = {}
        #: ``{node: {parameter: value}}`` added to the run's parameters (e.g. the navigation noise).
        self.extra_parameters = extra_parameters or {}
        self.namespace = names.namespace_of(namespace)
        self.viz_rate = (DEFAULT_VIZ_RATE if realtime else 0.0) if viz_rate is None else viz_rate
        self.out = out
        self.bag = out / "bag"
        self.domain_id = domain_id
        self.realtime = realtime
        self.timeout = timeout
        self.progress = Progress(scenario.duration, progress)
        self.group = ProcessGroup(out / "logs", ros_env(domain_id))
        self.detector_death: str | None = None
        self._at = 0  # the step the lock-step simulator was last run to
        self._setpoints_sent = 0
        self._node = None

    # ------------------------------------------------------------ processes

    def start_nodes(self) -> None:
        params = self.out / "params.yaml"
        data = node_parameters(self.scenario, self.bag, self.realtime, self.namespace, self.viz_rate)
        for node, values in self.extra_parameters.items():
            data.setdefault(f"/**/{node}", {"ros__parameters": {}})["ros__parameters"].update(values)
        params.write_text(yaml.safe_dump(data, sort_keys=False))
        args = ["--ros-args", "--params-file", str(params)]
        if self.namespace:
            args += ["-r", f"__ns:={self.namespace}"]
        nodes = nodes_for(self.scenario)
        if self.viz_rate > 0:
            nodes[VISUALIZER[0]] = VISUALIZER[1]
        if self.local_nodes is not None:
            nodes = {name: module for name, module in nodes.items() if name in self.local_nodes}
        self._args, self._modules = args, nodes
        for name, module in nodes.items():
            self.group.start_module(name, module, args)

    # ------------------------------------------------------------ --respawn

    def watched_topics(self) -> dict:
        """``--respawn``: what the runner node follows to tell when a restarted node is back."""
        from geometry_msgs.msg import WrenchStamped
        from nav_msgs.msg import Odometry
        from visualization_msgs.msg import MarkerArray

        from dp_interfaces.msg import AllocationStatus, FaultDetectorStatus, ThrusterHealth

        watch = {
            names.TOPIC_NAV_ODOM: (Odometry, contract.QOS_VIEW),
            names.TOPIC_ALLOCATION: (AllocationStatus, contract.QOS_VIEW),
            names.TOPIC_TAU_UC: (WrenchStamped, contract.QOS_VIEW),
            names.TOPIC_HEALTH: (ThrusterHealth, contract.QOS_LATCHED),
        }
        if DETECTOR[0] in self._modules:
            watch[names.TOPIC_FDI_STATUS] = (FaultDetectorStatus, contract.QOS_VIEW)
        if VISUALIZER[0] in self._modules:
            watch[names.TOPIC_VISUALIZATION] = (MarkerArray, contract.QOS_MONITOR)
        return watch

    def _start_spare(self, name: str) -> None:
        """A warm spare of ``name`` (``dp_bringup.spare``): imported and idle, the node's next replacement."""
        log = self.group.log_dir / f"{name}.log"
        offset = log.stat().st_size if log.exists() else 0
        self.spares[name] = (self.group.start_spare(name, self._modules[name], self._args), offset)

    def _spare_ready(self, name: str) -> bool:
        from dp_bringup.spare import READY

        proc, offset = self.spares[name]
        if proc.popen.poll() is not None:
            return True  # gone: that node restarts cold (its log says why)
        try:
            with proc.log_path.open("rb") as f:
                f.seek(offset)
                return READY.encode() in f.read()
        except OSError:
            return False

    def start_spares(self) -> None:
        """``--respawn``: one warm spare per respawned node, ready before the run starts (imports cost CPU)."""
        if not self.warm_spares:
            return
        for name in self._modules:
            if name in RESPAWNED:
                self._start_spare(name)
        self.wait_for(lambda: all(self._spare_ready(n) for n in self.spares), "the warm spares to finish their imports")

    def _respawn_dead(self) -> None:
        """Restart every respawned node that died, with the same parameters; report it on diagnostics.

        The replacement is the node's warm spare if it has one (imports done: it only has to
        create its node), else a fresh process.
        """
        from dp_graph.diagnostics import WARN

        for proc in list(self.group.processes):
            if proc.expected_exit or proc.popen.poll() is None or proc.name not in RESPAWNED:
                continue
            done = sum(1 for r in self.restarts if r["node"] == proc.name)
            if done >= MAX_RESPAWNS:
                continue  # check_alive ends the run with the node's last lines
            proc.expected_exit = True
            now, wall_ns = time.monotonic(), time.time_ns()
            spare = self.spares.pop(proc.name, (None, 0))[0]
            warm = spare is not None and self.group.activate(spare)
            if not warm:
                self.group.start_module(proc.name, self._modules[proc.name], self._args, append=True)
            node = self._node
            health = node.last(node.node.resolve_topic_name(names.TOPIC_HEALTH))
            last_out = node.last(node.node.resolve_topic_name(RESPAWNED[proc.name]))
            event = {
                "node": proc.name,
                "exit_code": proc.popen.returncode,
                "restart": done + 1,
                "warm": warm,
                "died_s": round(now - self._started, 3),
                "back_s": None,
                "recovery_s": None,
                "gap_s": None,
                "_t": now,
                "_wall_ns": wall_ns,
                # What the node's state must be once it is back: the accommodation announced before the death.
                "_effectiveness": list(health.effectiveness) if health is not None else None,
                "_last_stamp": _stamp_s(last_out),
                "_setpoint_subs": node.subscriber_gids(names.NODE_CONTROLLER, names.TOPIC_SETPOINT),
                "_setpoint_sent": None,
            }
            self.restarts.append(event)
            message = (
                f"node '{proc.name}' exited with code {proc.popen.returncode}; restarted it "
                f"(restart {done + 1} of at most {MAX_RESPAWNS}, {'warm spare' if warm else 'new process'})"
            )
            print(f"dp-run: {message}", file=sys.stderr, flush=True)
            node.report(
                WARN,
                message,
                {
                    "node": proc.name,
                    "exit_code": proc.popen.returncode,
                    "restart": done + 1,
                    "died_s": event["died_s"],
                    "warm": warm,
                },
            )

    def _back(self, event):
        """``(receipt time, message)`` of the restarted node's first correct output, or None.

        Correct: published by the new process (sent after the death; the dead one's last
        messages may still be in flight) and with the state the dead one had: the
        allocator's first allocation and the fault manager's first health with the
        accommodated effectiveness; the controller's first demand after it acknowledged
        the last set-point, which is sent to it again as soon as its subscription shows.
        """
        node = self._node
        name, since = event["node"], event["_wall_ns"]
        topic = node.node.resolve_topic_name(RESPAWNED[name])
        want = event["_effectiveness"]
        if name in (names.NODE_ALLOCATOR, names.NODE_FAULT_MANAGER):
            return node.first_after(topic, since, lambda m: want is None or list(m.effectiveness) == want)
        if name == names.NODE_CONTROLLER and node.ack is not None:
            if not (event["_setpoint_sent"] is not None and node.setpoint_restored()):
                self._restore_setpoint(event)
                return None
            return node.first_after(topic, node.ack_source_ns)
        return node.first_after(topic, since)

    def _restore_setpoint(self, event) -> None:
        """Send the last acknowledged set-point once the new controller subscribes; again if unacknowledged."""
        node = self._node
        sent = event["_setpoint_sent"]
        now = time.monotonic()
        if sent is not None and now - sent < SETPOINT_RESEND_S:
            return
        if not node.subscriber_gids(names.NODE_CONTROLLER, names.TOPIC_SETPOINT) - event["_setpoint_subs"]:
            return  # the new controller's subscription has not shown yet
        node.restore_setpoint()
        event["_setpoint_sent"] = now

    def _follow_restarts(self) -> None:
        """A restarted node is back at its first correct output (see :meth:`_back`); report it on diagnostics."""
        from dp_graph.diagnostics import OK

        for event in self.restarts:
            if event["back_s"] is not None:
                continue
            hit = self._back(event)
            if hit is None:
                continue
            received, msg = hit
            event["back_s"] = round(received - self._started, 3)
            event["recovery_s"] = round(received - event["_t"], 3)
            first = _stamp_s(msg)
            if event["node"] in PER_STEP_OUTPUT and first is not None and event["_last_stamp"] is not None:
                event["gap_s"] = round(first - event["_last_stamp"], 3)  # the outage on the output topic
            message = f"node '{event['node']}' back {event['recovery_s']:.2f} s after it died"
            print(f"dp-run: {message}", file=sys.stderr, flush=True)
            self._node.report(
                OK,
                message,
                {
                    "node": event["node"],
                    "restart": event["restart"],
                    "died_s": event["died_s"],
                    "back_s": event["back_s"],
                    "recovery_s": event["recovery_s"],
                    "gap_s": event["gap_s"],
                    "warm": event["warm"],
                },
            )
            if self.warm_spares and event["node"] not in self.spares:
                self._start_spare(event["node"])  # the next replacement, now that this one is back

    def _restartable(self, proc) -> bool:
        """``--respawn``: a node that the next check restarts (it may have died after this check's restarts)."""
        return (
            self.respawn
            and self._node is not None
            and proc.name in RESPAWNED
            and sum(1 for r in self.restarts if r["node"] == proc.name) < MAX_RESPAWNS
        )

    def check_alive(self) -> None:
        if self.respawn and self._node is not None:
            self._respawn_dead()
            self._follow_restarts()
        proc = self.group.crashed(excused=self._restartable)
        if proc is not None and proc.name == DETECTOR[0] and self.detector_death is None:
            # The detector is a monitor: the graph goes on without it, and the run says so.
            proc.expected_exit = True
            self.detector_death = (
                f"node 'fault_detector' exited with code {proc.popen.returncode} during the run; "
                f"the run went on without fault detection. Its last output lines ({proc.log_path}):\n{proc.tail()}"
            )
            print(f"dp-run: {self.detector_death}", file=sys.stderr)
            if self._node is not None:
                self._node.drop_detector_gate()
            proc = self.group.crashed(excused=self._restartable)
        if proc is not None:
            code = proc.popen.returncode
            raise RunError(
                f"node '{proc.name}' exited with code {code} during the run; its last output lines "
                f"({proc.log_path}):\n{proc.tail()}"
            )

    def wait_for(self, predicate, what: str, timeout: float | None = None) -> None:
        """Wait until ``predicate()`` holds, failing fast if a node dies."""
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        event = threading.Event()
        while not predicate():
            self.check_alive()
            if time.monotonic() > deadline:
                raise RunError(f"timed out after {self.timeout:.0f} s waiting for {what}", exit_code=4)
            event.wait(0.01)

    def call(self, client, request, what: str, servers: tuple[str, ...] = ()):
        """Call a service and wait for the reply.

        With ``--respawn`` a node among ``servers`` (the server and whatever it asks in
        turn) may die while the request is in flight: the reply then never comes, or
        says the server's own call timed out. Once one has restarted, the request,
        idempotent by contract, goes out again every ``CALL_RESEND_S`` until a reply
        says yes: a replacement's service may show as ready before it can hear a
        request, and a request sent then is lost.
        """
        deadline = time.monotonic() + self.timeout
        restarted = False
        reply = None
        while True:
            restarts = self._restart_count(servers)
            sent = time.monotonic()
            future = client.call_async(request)

            def settled():
                if future.done() or self._restart_count(servers) != restarts:
                    return True
                return (restarted and time.monotonic() - sent > CALL_RESEND_S) or time.monotonic() > deadline

            self.wait_for(settled, what, timeout=self.timeout + CALL_RESEND_S)
            if not restarted and self._restart_count(servers) != restarts:
                restarted = True
                print(
                    f"dp-run: {' or '.join(servers)} restarted before the reply came; asking again until answered "
                    f"(waiting for {what})",
                    file=sys.stderr,
                )
            if future.done():
                reply = future.result()
                if not restarted or (reply is not None and reply.success):
                    return reply
            else:
                client.remove_pending_request(future)
            if time.monotonic() > deadline:
                if reply is not None:
                    return reply  # the last refusal: the caller says what it was
                raise RunError(f"timed out after {self.timeout:.0f} s waiting for {what}", exit_code=4)

    def _restart_count(self, names: tuple[str, ...]) -> int:
        return sum(1 for r in self.restarts if r["node"] in names)

    # ------------------------------------------------------------ the run

    def run(self) -> int:
        from dp_bringup.runner_node import RunnerNode

        self.out.mkdir(parents=True, exist_ok=True)
        previous = signal.signal(signal.SIGTERM, _raise_interrupt)
        node = None
        try:
            self.start_nodes()
            # A host without the timeline is not the graph's dp-run: its node has a name of its own.
            name = names.NODE_RUNNER if self.timeline else f"{names.NODE_RUNNER}_host_{os.getpid()}"
            node = self._node = RunnerNode(
                self.scenario,
                self.domain_id,
                self.namespace,
                name=name,
                follow=not self.timeline,
                watch=self.watched_topics() if self.respawn else None,
                recorder_status=self.timeline or names.NODE_RECORDER in self._modules,
            )
            if self.timeline:
                connections = connections_for(self.scenario, self.realtime)
                try:
                    self.wait_for(lambda: node.graph_ready(connections), "every node, topic and service to be matched")
                except RunError as exc:
                    missing = node.graph_missing(connections)
                    raise RunError(
                        f"{exc}; still missing: {'; '.join(missing) or 'nothing (matched at the last moment)'}",
                        exc.exit_code,
                    ) from None
                if self.respawn:
                    self.start_spares()
                start = self._started = time.monotonic()
                self.play(node)
                self._ended = "final step"
            else:
                start = self._started = time.monotonic()
                self.follow(node)
            wall = time.monotonic() - start
        except RunError as exc:
            print(f"dp-run: {exc}", file=sys.stderr)
            if self.local_nodes is not None:
                self._ended = f"error (exit {exc.exit_code})"
                self._write_host(math.nan)
            return exc.exit_code
        except KeyboardInterrupt:
            print("\ndp-run: interrupted; stopping every node", file=sys.stderr)
            if self.local_nodes is not None:
                self._ended = "interrupted"
                self._write_host(math.nan)
            return 130
        finally:
            if node is not None:
                node.close()
            self.group.stop_all()
            signal.signal(signal.SIGTERM, previous)
        return self.finish(wall)

    def follow(self, node) -> None:
        """``--no-timeline``: wait for this host's nodes, then follow the run to its final step.

        The run begins when another host's dp-run starts the simulator; this host
        waits ``--timeout`` s for its first step. It has reached the final step when
        ``N + 1`` states were seen on ``dp/sim/odom``, or, should some be lost to a
        partition (the simulator on another host), ``FOLLOW_SLACK_S`` after the
        scenario's duration from the first. A recorder here then gets every state
        and applied force; then LINGER_S for the other host's recorder.
        """
        local = set(self._modules)
        self.wait_for(lambda: local <= node.node_names(), f"this host's nodes ({', '.join(sorted(local))}) to come up")
        print(
            f"dp-run: {', '.join(sorted(local))} up; waiting for the timeline host to start the run",
            file=sys.stderr,
            flush=True,
        )
        self.wait_for(lambda: node.states_seen > 0, "the run to begin (the timeline host's first step)")
        first = time.monotonic()
        N = self.scenario.steps
        duration = self.scenario.duration
        self.wait_for(
            lambda: node.states_seen >= N + 1 or time.monotonic() - first >= duration + FOLLOW_SLACK_S,
            "the final step",
            timeout=self.timeout + duration * 2,
        )
        self.progress.show(duration, final=True)
        if names.NODE_RECORDER in local:
            ns = self.namespace
            self._wait_recorded(
                node,
                {
                    names.resolve(names.TOPIC_SIM_ODOM, ns): N + 1,
                    names.resolve(names.TOPIC_SIM_FORCE, ns): N,
                },
            )
        end = time.monotonic() + LINGER_S
        self.wait_for(lambda: time.monotonic() >= end, "the linger after the final step")
        self._ended = "final step"

    def _write_host(self, wall: float) -> None:
        """``--nodes``: OUT/host.json, what this host ran and how its part ended."""
        node = self._node
        info = {
            "nodes": sorted(self._modules),
            "timeline": self.timeline,
            "domain_id": self.domain_id,
            "namespace": self.namespace,
            "ended": getattr(self, "_ended", "error"),
            "wall_time": None if math.isnan(wall) else wall,
            "states_seen": node.states_seen if node is not None and not self.timeline else None,
            "recorder_here": names.NODE_RECORDER in self._modules,
            "discovery": {k: os.environ.get(k) for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS")},
        }
        if self.respawn:
            info["restarts"] = [{k: v for k, v in r.items() if not k.startswith("_")} for r in self.restarts]
        (self.out / "host.json").write_text(json.dumps(info, indent=2) + "\n")

    def play(self, node) -> None:
        scenario = self.scenario
        N = scenario.steps
        events: dict[int, list] = {}
        for k, setpoint in scenario.setpoint_schedule():
            events.setdefault(k, []).append(("setpoint", setpoint))
        for k, fault in scenario.fault_schedule():
            events.setdefault(k, []).append(("fault", fault))
        ns = self.namespace
        if self.realtime:
            self._play_realtime(node, events)
            # Every step's state and applied force is recorded (the control topics
            # may carry one more: the demand computed on the final state).
            expected = {
                names.resolve(names.TOPIC_SIM_ODOM, ns): N + 1,
                names.resolve(names.TOPIC_SIM_FORCE, ns): N,
            }
            self._wait_recorded(node, expected)
            return
        self._apply(node, 0, events.get(0, []))
        for k in sorted(k for k in events if 0 < k < N):
            self._run_until(node, k)
            self._apply(node, k, events[k])
        self._run_until(node, N)
        expected = {names.resolve(t, ns): N for t in names.PER_STEP_TOPICS} | {
            names.resolve(t, ns): N + 1 for t in names.PER_STATE_TOPICS
        }
        if scenario.fault_detection and self.detector_death is None:
            expected[names.resolve(names.TOPIC_FDI_STATUS, ns)] = N
        self._wait_recorded(node, expected)
        self.progress.show(scenario.duration, final=True)

    def _latched_recorded(self, node) -> dict[str, int]:
        """What the recorder must hold of the latched topics: every set-point sent, its
        acknowledgement, and every health message dp-run has seen."""
        sent = {
            names.resolve(t, self.namespace): self._setpoints_sent
            for t in (names.TOPIC_SETPOINT, names.TOPIC_SETPOINT_ACTIVE)
        }
        return sent | node.latched_seen()

    def _hold_for_recorder(self, node) -> None:
        """Lock-step: the next event only once the recorder holds every latched message so far.

        Those publishers keep one message (the state, for late joiners), so a recorder still
        behind on one would lose it to the next. Real time does not wait: events keep their
        wall-clock times, whatever the recorder does.
        """
        if not self.realtime:
            self.wait_for(
                lambda: node.recorded_at_least(self._latched_recorded(node)),
                "the recorder to hold every latched message",
            )

    def _wait_recorded(self, node, expected: dict[str, int]) -> None:
        if not self.realtime:
            # Lock-step promises the whole run in the bag; real time records what arrived (a
            # partition or a restart can re-deliver a latched message to one reader only).
            expected = expected | self._latched_recorded(node)
        try:
            self.wait_for(lambda: node.recorded_at_least(expected), "the recorder to hold every message")
        except RunError as exc:
            short = ", ".join(
                f"{t} {node.counts.get(t, 0)} of {n}" for t, n in expected.items() if node.counts.get(t, 0) < n
            )
            raise RunError(f"{exc} (short: {short})", exit_code=exc.exit_code) from None

    def _run_until(self, node, k: int) -> None:
        """Step the simulator to ``k`` in chunks the recorder can keep up with.

        The recorder is off the lock-step critical path, so on a loaded host it can
        fall behind. Its publishers keep the last ``contract.QOS_STEP.depth``
        messages per topic; a recorder further behind than that would lose some.
        Before each chunk the run therefore waits until the recorder holds every
        per-step topic to within ``RECORDER_MAX_LAG`` steps of the simulator.
        """
        timeout = self.timeout + self.scenario.duration * 10
        while self._at < k:
            target = min(k, self._at + RUN_CHUNK_STEPS)
            floor = {names.resolve(t, self.namespace): self._at - RECORDER_MAX_LAG for t in names.PER_STEP_TOPICS}
            self.wait_for(
                lambda: node.recorded_at_least(floor), f"the recorder to catch up with step {self._at}", timeout=timeout
            )
            future = node.run_until(target)

            def done():
                self.progress.show(node.recorded_sim_time())
                return future.done()

            self.wait_for(done, f"the simulator to reach step {target}", timeout=timeout)
            response = future.result()
            if response is None or not response.success:
                raise RunError(
                    f"the simulator refused to run to step {target}: {getattr(response, 'message', 'no response')}"
                )
            self._at = target

    def _apply(self, node, k: int, events) -> None:
        t_k = k / self.scenario.control_rate
        for kind, value in events:
            self._hold_for_recorder(node)
            if kind == "setpoint":
                node.publish_setpoint(value, k)
                self._setpoints_sent += 1
                self.wait_for(
                    node.setpoint_acknowledged,
                    f"the controller to acknowledge the set-point at t = {t_k} s",
                )
            else:
                self._apply_fault(node, value, t_k)

    def _apply_fault(self, node, fault, t_k: float) -> None:
        from dp_interfaces.srv import SetThrusterFault

        k = self.scenario.step_of(fault.t)
        request = SetThrusterFault.Request(
            thruster=fault.thruster,
            failed=fault.failed,
            kind=fault.kind,
            efficiency=fault.efficiency,
            stuck_force=fault.force if fault.force is not None else 0.0,
            use_stuck_force=fault.force is not None,
            effective_step=0 if self.realtime else k,
            source="scenario",
        )
        reply = self.call(node.sim_failure, request, f"the simulator to inject the fault at t = {t_k} s")
        if not reply.success:
            raise RunError(f"physical fault at t = {t_k} s refused: {reply.message}")
        if fault.accommodate:
            request.stuck_force = reply.held_force  # what the thruster holds, known to the operator who announces it
            reply = self.call(
                node.fault_manager,
                request,
                f"the fault manager to accommodate the fault at t = {t_k} s",
                servers=(names.NODE_FAULT_MANAGER, names.NODE_ALLOCATOR),
            )
            if not reply.success:
                raise RunError(f"accommodation at t = {t_k} s refused: {reply.message}")
        print(
            f"dp-run: t = {t_k:g} s: {fault.thruster} {fault.kind if fault.failed else 'restored'}"
            f"{' and accommodated' if fault.accommodate else ' (not accommodated)'}",
            file=sys.stderr,
        )

    def _play_realtime(self, node, events) -> None:
        """Events at their wall-clock times while the simulator steps to the final step on its own timer."""
        pending = sorted(events.items())
        duration = self.scenario.duration
        N = self.scenario.steps
        # Events at t = 0 first, before the first step is taken.
        while pending and pending[0][0] == 0:
            self._apply(node, *pending.pop(0))
        future = node.run_until(N)
        start = time.monotonic()
        while not future.done():
            elapsed = time.monotonic() - start
            while pending and pending[0][0] / self.scenario.control_rate <= elapsed:
                self._apply(node, *pending.pop(0))
            self.progress.show(min(elapsed, duration))
            self.wait_for(
                lambda: future.done() or time.monotonic() - start >= elapsed + 0.1,
                "the next wall-clock tick",
                timeout=self.timeout + duration * 2,
            )
        response = future.result()
        if response is None or not response.success:
            raise RunError(f"the simulator refused to run to step {N}: {getattr(response, 'message', 'no response')}")
        for k, evs in pending:  # events on the last step, if the simulator got there first
            self._apply(node, k, evs)
        self.progress.show(duration, final=True)

    # ------------------------------------------------------------ summary

    def finish(self, wall: float) -> int:
        from dp_analysis.analysis import load_run, read_messages

        if self.local_nodes is not None:
            self._write_host(wall)
            if names.NODE_RECORDER not in self._modules:
                print(
                    f"dp-run: this host's part ended ({self._ended}); wrote {self.out / 'host.json'} "
                    "(the bag and summary are on the recorder's host)",
                    file=sys.stderr,
                )
                return 0

        try:
            run = load_run(self.bag)
            _, counts = read_messages(self.bag, topics=set())
        except ValueError as exc:
            print(f"dp-run: the run finished but its bag cannot be analysed: {exc}", file=sys.stderr)
            return 5
        result = metric_summary(run)
        result["wall_time"] = wall
        result["real_time_factor"] = result["sim_time"] / wall if wall > 0 else math.inf
        result["mode"] = "realtime" if self.realtime else "lockstep"
        result["domain_id"] = self.domain_id
        result["namespace"] = self.namespace
        result["bag"] = str(self.bag)
        result["messages"] = dict(sorted(counts.items()))
        if self.respawn:
            result["restarts"] = [{k: v for k, v in r.items() if not k.startswith("_")} for r in self.restarts]
        if self.scenario.fault_detection:
            result["fault_detector"] = {"alive": self.detector_death is None, "report": self.detector_death or ""}
        (self.out / "summary.json").write_text(json.dumps(result, indent=2) + "\n")
        from dp_core.cli import format_summary

        print(format_summary(result))
        print(f"dp-run: wrote {self.out / 'summary.json'} and the bag {self.bag}")
        if self.detector_death is not None:
            print(
                f"dp-run: the run completed without fault detection from some step on: {self.detector_death.splitlines()[0]}",
                file=sys.stderr,
            )
            return EXIT_DETECTOR_DIED
        return 0


def _stamp_s(msg) -> float | None:
    """A message's header stamp in seconds (None for no message or one without a header)."""
    header = getattr(msg, "header", None)
    return None if header is None else header.stamp.sec + header.stamp.nanosec * 1e-9


def load_node_parameters(path: Path) -> dict[str, dict]:
    """``--params FILE``: ``{node name: {parameter: value}}`` for nodes of the graph; ConfigError names what is wrong."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: cannot read ({exc})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: must be a mapping of node name to parameters")
    for node, values in data.items():
        if node not in NODE_NAMES:
            raise ConfigError(f"{path}: key '{node}': not a node of the graph ({', '.join(NODE_NAMES)})")
        if not isinstance(values, dict) or not all(isinstance(k, str) for k in values):
            raise ConfigError(f"{path}: key '{node}': must be a mapping of parameter name to value")
    return data


def parse_nodes(value: str | None, realtime: bool, no_timeline: bool) -> frozenset[str] | None:
    """``--nodes`` as a set of node names (None: the whole graph here); ValueError names the flag and the fault."""
    if value is None:
        if no_timeline:
            raise ValueError("--no-timeline needs --nodes (a host running the whole graph plays its own timeline)")
        return None
    if not realtime:
        raise ValueError(
            "--nodes needs --realtime (a lock-step graph steps in one clock; it is not split across hosts)"
        )
    names = [n.strip() for n in value.split(",")]
    if not any(names):
        raise ValueError("--nodes: empty list; name at least one node")
    if "" in names:
        raise ValueError(f"--nodes: empty name in {value!r}")
    unknown = [n for n in names if n not in NODE_NAMES]
    if unknown:
        raise ValueError(f"--nodes: unknown node {', '.join(repr(n) for n in unknown)}; known: {', '.join(NODE_NAMES)}")
    return frozenset(names)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="dp-run", description="Run a scenario through the ROS 2 node graph and record it."
    )
    parser.add_argument("scenario", help="scenario YAML file")
    parser.add_argument("--out", type=Path, help="output directory (default runs/<scenario name>)")
    parser.add_argument("--realtime", action="store_true", help="wall-clock timers instead of lock-step")
    parser.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID to use (default: a fresh one)")
    parser.add_argument("--force", action="store_true", help="replace an existing output directory")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--timeout", type=float, default=60.0, help="seconds to wait for any one graph event (default 60)"
    )
    parser.add_argument(
        "--namespace",
        default="",
        metavar="NS",
        help="run every node in namespace NS (e.g. vessel1); names resolve under it, /clock stays global",
    )
    parser.add_argument(
        "--viz-rate",
        type=float,
        metavar="HZ",
        help=f"markers on 'visualization' per second (default {DEFAULT_VIZ_RATE:g} in real time, 0 = off in lock-step)",
    )
    parser.add_argument(
        "--params",
        type=Path,
        metavar="FILE",
        help="YAML of node parameters over the scenario's: {node name: {parameter: value}}",
    )
    parser.add_argument(
        "--respawn",
        action="store_true",
        help=f"real time: restart {', '.join(RESPAWNED)} when one dies (at most {MAX_RESPAWNS} times each)",
    )
    parser.add_argument(
        "--cold-respawn",
        action="store_true",
        help="with --respawn: restart in a new process instead of a warm spare (slower; saves a process per node)",
    )
    parser.add_argument(
        "--nodes",
        metavar="NAME,NAME,...",
        help=f"real time: start only these nodes on this host ({', '.join(NODE_NAMES)}); "
        "the others run under a dp-run on another host",
    )
    parser.add_argument(
        "--no-timeline",
        action="store_true",
        help="with --nodes: leave set-points, faults and the start to the dp-run on another host; "
        "follow the run and end after its final step",
    )
    args = parser.parse_args(argv)
    if args.cold_respawn and not args.respawn:
        print("dp-run: --cold-respawn needs --respawn", file=sys.stderr)
        return 2
    try:
        local_nodes = parse_nodes(args.nodes, args.realtime, args.no_timeline)
    except ValueError as exc:
        print(f"dp-run: {exc}", file=sys.stderr)
        return 2
    if args.respawn and not args.realtime:
        print("dp-run: --respawn needs --realtime (a lock-step run cannot lose a step and stay exact)", file=sys.stderr)
        return 2
    try:
        namespace = names.namespace_of(args.namespace)
    except ValueError as exc:
        print(f"dp-run: --namespace: {exc}", file=sys.stderr)
        return 2
    if args.viz_rate is not None and not (0.0 <= args.viz_rate <= 100.0):
        print(f"dp-run: --viz-rate must lie in 0..100 Hz, got {args.viz_rate}", file=sys.stderr)
        return 2
    try:
        scenario = load_scenario(args.scenario)
    except ConfigError as exc:
        print(f"dp-run: {exc}", file=sys.stderr)
        return 2
    if local_nodes is not None:
        if DETECTOR[0] in local_nodes and not scenario.fault_detection:
            print(f"dp-run: --nodes: {DETECTOR[0]} runs only in a scenario with fault_detection: true", file=sys.stderr)
            return 2
        if VISUALIZER[0] in local_nodes and args.viz_rate == 0:
            print(f"dp-run: --nodes: {VISUALIZER[0]} named but --viz-rate is 0", file=sys.stderr)
            return 2
        if VISUALIZER[0] not in local_nodes and args.viz_rate is None:
            args.viz_rate = 0.0  # markers only on the host that names the visualizer
    try:
        extra = load_node_parameters(args.params) if args.params is not None else {}
    except ConfigError as exc:
        print(f"dp-run: --params: {exc}", file=sys.stderr)
        return 2
    out = args.out or Path("runs") / scenario.name
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        if not args.force:
            print(f"dp-run: {out} exists; not overwriting it without --force", file=sys.stderr)
            return 2
        shutil.rmtree(out) if out.is_dir() else out.unlink()
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        print(f"dp-run: --domain-id must lie in 0..232, got {args.domain_id}", file=sys.stderr)
        return 2
    domain_id = args.domain_id if args.domain_id is not None else fresh_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    where = f" in namespace {namespace}" if namespace else ""
    print(
        f"dp-run: {scenario.name} on ROS_DOMAIN_ID={domain_id}{where} ({'real time' if args.realtime else 'lock-step'}), output {out}",
        file=sys.stderr,
    )
    if local_nodes is not None:
        discovery = ", ".join(
            f"{k}={os.environ[k]}" for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS") if k in os.environ
        )
        print(
            f"dp-run: this host runs {', '.join(sorted(local_nodes))}"
            f"{'' if not args.no_timeline else ' (timeline on another host)'}; {discovery}",
            file=sys.stderr,
        )
    runner = Runner(
        scenario,
        out,
        domain_id,
        args.realtime,
        not args.no_progress,
        args.timeout,
        namespace=namespace,
        viz_rate=args.viz_rate,
        respawn=args.respawn,
        warm_spares=not args.cold_respawn,
        nodes=local_nodes,
        timeline=not args.no_timeline,
        extra_parameters=extra,
    )
    return runner.run()


if __name__ == "__main__":
    sys.exit(main())
