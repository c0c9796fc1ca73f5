"""dp-run's node processes while a run lasts: started, watched, and (``--respawn``) restarted.

:meth:`Supervisor.check_alive` is what every wait of the run calls between
polls: a dead node ends the run (exit 3), except the fault detector (a monitor:
the run goes on without it, and says so) and, with ``--respawn``, the nodes of
:data:`RESPAWNED`, which are replaced by a warm spare (``dp_bringup.spare``) or
a new process and followed until their first correct output.
"""

from __future__ import annotations

import sys
import time

from dp_bringup.graph_spec import DETECTOR, VISUALIZER
from dp_bringup.processes import ProcessGroup
from dp_bringup.waits import RunError
from dp_graph import contract, names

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


class Supervisor:
    """The run's node processes (a :class:`ProcessGroup`) and, with ``--respawn``, their restarts."""

    def __init__(self, group: ProcessGroup, respawn: bool = False, warm_spares: bool = True):
        self.group = group
        self.respawn = respawn
        #: ``--respawn``: a dead node is replaced by its warm spare (``dp_bringup.spare``), not a new process.
        self.warm_spares = respawn and warm_spares
        self.spares: dict = {}  # node -> (its waiting spare, offset of its log at the spare's start)
        #: ``--respawn``: one entry per restart (node, exit code, times from the start of the run, s).
        self.restarts: list[dict] = []
        #: Set once the fault detector died: what the summary says about it.
        self.detector_death: str | None = None
        #: The runner node (:class:`dp_bringup.runner_node.RunnerNode`) once it exists.
        self.node = None
        #: ``time.monotonic()`` at the start of the run: restart times are from here.
        self.started = time.monotonic()
        self.modules: dict[str, str] = {}
        self._args: list[str] = []

    def start(self, modules: dict[str, str], args: list[str]) -> None:
        """Every node of ``modules`` (name -> module) as its own process, with the ROS arguments ``args``."""
        self.modules, self._args = dict(modules), list(args)
        self.group.start_modules(self.modules, self._args)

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
        if DETECTOR[0] in self.modules:
            watch[names.TOPIC_FDI_STATUS] = (FaultDetectorStatus, contract.QOS_VIEW)
        if VISUALIZER[0] in self.modules:
            watch[names.TOPIC_VISUALIZATION] = (MarkerArray, contract.QOS_MONITOR)
        return watch

    def _start_spare(self, name: str) -> None:
        """A warm spare of ``name`` (``dp_bringup.spare``): imported and idle, the node's next replacement."""
        log = self.group.log_dir / f"{name}.log"
        offset = log.stat().st_size if log.exists() else 0
        self.spares[name] = (self.group.start_spare(name, self.modules[name], self._args), offset)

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

    def start_spares(self, waiter) -> None:
        """``--respawn``: one warm spare per respawned node, ready before the run starts (imports cost CPU)."""
        if not self.warm_spares:
            return
        for name in self.modules:
            if name in RESPAWNED:
                self._start_spare(name)
        waiter.wait_for(
            lambda: all(self._spare_ready(n) for n in self.spares), "the warm spares to finish their imports"
        )

    def _respawn_dead(self) -> None:
        """Restart every respawned node that died, with the same parameters; report it on diagnostics.

        The replacement is the node's warm spare if it has one (imports done: it only has to
        create its node), else a fresh process.
        """
        from dp_graph.diagnostics import WARN

        for proc in list(self.group.processes):
            if proc.expected_exit or proc.popen.poll() is None or proc.name not in RESPAWNED:
                continue
            done = self.restart_count((proc.name,))
            if done >= MAX_RESPAWNS:
                continue  # check_alive ends the run with the node's last lines
            proc.expected_exit = True
            now, wall_ns = time.monotonic(), time.time_ns()
            spare = self.spares.pop(proc.name, (None, 0))[0]
            warm = spare is not None and self.group.activate(spare)
            if not warm:
                self.group.start_module(proc.name, self.modules[proc.name], self._args, append=True)
            node = self.node
            health = node.last(node.node.resolve_topic_name(names.TOPIC_HEALTH))
            last_out = node.last(node.node.resolve_topic_name(RESPAWNED[proc.name]))
            event = {
                "node": proc.name,
                "exit_code": proc.popen.returncode,
                "restart": done + 1,
                "warm": warm,
                "died_s": round(now - self.started, 3),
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
        node = self.node
        name, since = event["node"], event["_wall_ns"]
        topic = node.node.resolve_topic_name(RESPAWNED[name])
        want = event["_effectiveness"]
        if name == names.NODE_ALLOCATOR:
            # Not its zero-thrust reports while it waits for the accommodation state.
            return node.first_after(
                topic, since, lambda m: not m.watchdog_tripped and (want is None or list(m.effectiveness) == want)
            )
        if name == names.NODE_FAULT_MANAGER:
            return node.first_after(topic, since, lambda m: want is None or list(m.effectiveness) == want)
        if name == names.NODE_CONTROLLER and node.ack is not None:
            if not (event["_setpoint_sent"] is not None and node.setpoint_restored()):
                self._restore_setpoint(event)
                return None
            return node.first_after(topic, node.ack_source_ns)
        return node.first_after(topic, since)

    def _restore_setpoint(self, event) -> None:
        """Send the last acknowledged set-point once the new controller subscribes; again if unacknowledged."""
        node = self.node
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
            event["back_s"] = round(received - self.started, 3)
            event["recovery_s"] = round(received - event["_t"], 3)
            first = _stamp_s(msg)
            if event["node"] in PER_STEP_OUTPUT and first is not None and event["_last_stamp"] is not None:
                event["gap_s"] = round(first - event["_last_stamp"], 3)  # the outage on the output topic
            message = f"node '{event['node']}' back {event['recovery_s']:.2f} s after it died"
            print(f"dp-run: {message}", file=sys.stderr, flush=True)
            self.node.report(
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
            and self.node is not None
            and proc.name in RESPAWNED
            and self.restart_count((proc.name,)) < MAX_RESPAWNS
        )

    def restart_count(self, nodes: tuple[str, ...]) -> int:
        return sum(1 for r in self.restarts if r["node"] in nodes)

    def public_restarts(self) -> list[dict]:
        """The restarts as summary.json and host.json give them (without the bookkeeping fields)."""
        return [{k: v for k, v in r.items() if not k.startswith("_")} for r in self.restarts]

    # ------------------------------------------------------------ deaths

    def check_alive(self) -> None:
        """Restart what ``--respawn`` restarts; RunError (exit 3) for any other node that died."""
        if self.respawn and self.node is not None:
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
            if self.node is not None:
                self.node.drop_detector_gate()
            proc = self.group.crashed(excused=self._restartable)
        if proc is not None:
            code = proc.popen.returncode
            raise RunError(
                f"node '{proc.name}' exited with code {code} during the run; its last output lines "
                f"({proc.log_path}):\n{proc.tail()}"
            )


def _stamp_s(msg) -> float | None:
    """A message's header stamp in seconds (None for no message or one without a header)."""
    header = getattr(msg, "header", None)
    return None if header is None else header.stamp.sec + header.stamp.nanosec * 1e-9
