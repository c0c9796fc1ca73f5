"""dp-run's orchestration: start the graph, play the timeline (or follow it), stop everything, summarise.

:class:`Runner` ties the jobs of the run together, each in a module of its own:
the graph and its parameters (:mod:`~dp_bringup.graph_spec`), the processes
and restarts (:mod:`~dp_bringup.supervisor`), the timeline
(:mod:`~dp_bringup.timeline`), the recorder's waits
(:mod:`~dp_bringup.recording`), signals (:mod:`~dp_bringup.signals`) and the
summary (:mod:`~dp_bringup.summary`). Whatever ends the run (its final step, a
limit, a dead node, Ctrl-C), the runner node is closed and every process
stopped, each within a bound.
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

from dp_bringup.graph_spec import DEFAULT_VIZ_RATE, connections_for, modules_for, node_parameters, write_parameters
from dp_bringup.processes import ProcessGroup
from dp_bringup.recording import Recording, complete_run
from dp_bringup.signals import Interrupts
from dp_bringup.summary import ensure_readable, write_host, write_summary
from dp_bringup.supervisor import Supervisor
from dp_bringup.timeline import Progress, Timeline
from dp_bringup.waits import (
    EXIT_INCOMPLETE,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_TIMEOUT,
    GRAPH_POLL_S,
    RunError,
    Waiter,
)
from dp_core.config import Scenario
from dp_graph import names
from dp_graph.domain import ros_env

#: How long the nodes have to end after SIGINT at the end of a run (the recorder closes its bag) ...
STOP_S = 10.0
#: ... and after an interrupt (then SIGTERM, then SIGKILL: see ProcessGroup.stop_all).
STOP_INTERRUPTED_S = 3.0
#: How long closing the runner node may take (its DDS calls can hang on a congested link) ...
CLOSE_S = 4.0
#: ... and after an interrupt.
CLOSE_INTERRUPTED_S = 2.0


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
        record_timeout: float | None = None,
    ):
        self.scenario = scenario
        #: ``--nodes``: the nodes started on this host (None: the whole graph).
        self.local_nodes = nodes
        #: False (``--no-timeline``): another host's dp-run plays set-points, faults and the start.
        self.timeline = timeline
        self.respawn = respawn
        #: ``{node: {parameter: value}}`` added to the run's parameters (e.g. the navigation noise).
        self.extra_parameters = extra_parameters or {}
        self.namespace = names.namespace_of(namespace)
        self.viz_rate = (DEFAULT_VIZ_RATE if realtime else 0.0) if viz_rate is None else viz_rate
        self.out = out
        self.bag = out / "bag"
        self.domain_id = domain_id
        self.realtime = realtime
        self.timeout = timeout
        #: ``--record-timeout``: the limit of each wait on the recorder.
        self.record_timeout = timeout if record_timeout is None else record_timeout
        self.progress = Progress(scenario.duration, progress)
        self.group = ProcessGroup(out / "logs", ros_env(domain_id))
        self.supervisor = Supervisor(self.group, respawn=respawn, warm_spares=warm_spares)
        self.waiter = Waiter(timeout, check=self.supervisor.check_alive)
        self.node = None
        self.player: Timeline | None = None
        #: How this host's part ended (host.json).
        self.ended = "error"
        #: The timeline (or following it) has begun: from here a limit leaves a summary of what there is.
        self.began = False
        #: Something of the run could not be ended in time (its exit must not wait for it).
        self.abandoned = False

    @property
    def recorder_here(self) -> bool:
        return names.NODE_RECORDER in self.supervisor.modules

    # ------------------------------------------------------------ the run

    def run(self) -> int:
        """The whole run: start, play (or follow), stop, summary; the exit code."""
        self.out.mkdir(parents=True, exist_ok=True)
        with Interrupts(on_force=self.group.kill_all) as interrupts:
            outcome = None
            try:
                outcome = self._play()
            except RunError as exc:
                outcome = exc
            except KeyboardInterrupt:
                outcome = None
            finally:
                try:
                    with interrupts.shielded():
                        self._stop(interrupts)
                except KeyboardInterrupt:
                    # The first signal landed just before the shield went up: stop now, shielded
                    # (the handler raises only once).
                    with interrupts.shielded():
                        self._stop(interrupts)
            if outcome is None or interrupts.interrupted:
                return self._interrupted()
            try:
                # The bag's repair renames directories and the summary is one file: neither is cut
                # short by a signal (the force timer still ends a finish that hangs).
                with interrupts.shielded():
                    return self._finish(outcome)
            except KeyboardInterrupt:
                return self._interrupted()

    def _play(self) -> float:
        """Start the nodes, play the timeline (or follow another host's); the wall time from the start."""
        from dp_bringup.runner_node import RunnerNode

        self._start_nodes()
        # A host without the timeline is not the graph's dp-run: its node has a name of its own.
        name = names.NODE_RUNNER if self.timeline else f"{names.NODE_RUNNER}_host_{os.getpid()}"
        node = self.node = RunnerNode(
            self.scenario,
            self.domain_id,
            self.namespace,
            name=name,
            follow=not self.timeline,
            watch=self.supervisor.watched_topics() if self.respawn else None,
            recorder_status=self.timeline or self.recorder_here,
        )
        self.supervisor.node = node
        recording = Recording(node, self.waiter, self.namespace, self.realtime, self.record_timeout)
        self.player = Timeline(
            self.scenario, node, self.waiter, recording, self.supervisor, self.realtime, self.namespace, self.progress
        )
        if self.timeline:
            self._wait_graph(node)
            if self.respawn:
                self.supervisor.start_spares(self.waiter)
            start = self.supervisor.started = time.monotonic()
            self.began = True
            self.player.play()
        else:
            start = self.supervisor.started = time.monotonic()
            self.began = True
            self.player.follow(set(self.supervisor.modules), self.recorder_here)
        self.ended = "final step"
        return time.monotonic() - start

    def _start_nodes(self) -> None:
        params = self.out / "params.yaml"
        data = node_parameters(self.scenario, self.bag, self.realtime, self.namespace, self.viz_rate)
        write_parameters(params, data, self.extra_parameters)
        args = ["--ros-args", "--params-file", str(params)]
        if self.namespace:
            args += ["-r", f"__ns:={self.namespace}"]
        self.supervisor.start(modules_for(self.scenario, self.viz_rate, self.local_nodes), args)

    def _wait_graph(self, node) -> None:
        connections = connections_for(self.scenario, self.realtime)
        try:
            self.waiter.wait_for(
                lambda: node.graph_ready(connections),
                "every node, topic and service to be matched",
                poll=GRAPH_POLL_S,
            )
        except RunError as exc:
            missing = node.graph_missing(connections)
            raise RunError(
                f"{exc}; still missing: {'; '.join(missing) or 'nothing (matched at the last moment)'}",
                exc.exit_code,
            ) from None

    def _stop(self, interrupts: Interrupts) -> None:
        """Close the runner node and stop every process, each within its limit, shorter after an interrupt."""
        hurried = interrupts.interrupted
        self.group.interrupt_all()  # the nodes end (the recorder closes its bag) while ours closes
        if self.node is not None and not self.node.close(CLOSE_INTERRUPTED_S if hurried else CLOSE_S):
            self.abandoned = True
            print("dp-run: the runner node did not close in time; leaving it to the exit", file=sys.stderr)
        forced = self.group.stop_all(STOP_INTERRUPTED_S if hurried else STOP_S, hurry=interrupts.again)
        if any(p.popen.poll() is None for p in self.group.processes):
            self.abandoned = True
        if forced:
            print(
                f"dp-run: {', '.join(sorted({p.name for p in forced}))} did not end on SIGINT; "
                "stopped with SIGTERM or SIGKILL",
                file=sys.stderr,
            )

    # ------------------------------------------------------------ the outcome

    def _interrupted(self) -> int:
        print("\ndp-run: interrupted; stopped every node", file=sys.stderr)
        if self.recorder_here and self.bag.is_dir() and not (self.bag / "metadata.yaml").is_file():
            print(
                f"dp-run: the bag {self.bag} was not closed; dp-replay --repair {self.bag} rebuilds it", file=sys.stderr
            )
        if self.local_nodes is not None:
            self.ended = "interrupted"
            self._write_host(math.nan)
        return EXIT_INTERRUPTED

    def _finish(self, outcome: float | RunError) -> int:
        """After the stop: host.json (``--nodes``), and summary.json where the recorder ran; the exit code.

        A run that ended on a limit once its timeline had begun (exit 7, or 4) is summarised
        too, with what it lacks (``incomplete``); any other error only says why it ended.
        """
        error = outcome if isinstance(outcome, RunError) else None
        wall = outcome if error is None else (time.monotonic() - self.supervisor.started if self.began else math.nan)
        if error is not None:
            print(f"dp-run: {error}", file=sys.stderr)
            self.ended = f"error (exit {error.exit_code})"
        if self.local_nodes is not None:
            self._write_host(wall if error is None else math.nan)
        summarised = error is None or (self.began and error.exit_code in (EXIT_INCOMPLETE, EXIT_TIMEOUT))
        if not (summarised and self.recorder_here):
            if error is None:
                print(
                    f"dp-run: this host's part ended ({self.ended}); wrote {self.out / 'host.json'} "
                    "(the bag and summary are on the recorder's host)",
                    file=sys.stderr,
                )
            return EXIT_OK if error is None else error.exit_code
        note = ensure_readable(self.bag)
        if note:
            print(f"dp-run: {note}", file=sys.stderr)
        fields = {
            "mode": "realtime" if self.realtime else "lockstep",
            "domain_id": self.domain_id,
            "namespace": self.namespace,
        }
        return write_summary(
            self.out,
            self.bag,
            wall,
            fields,
            self.supervisor.public_restarts() if self.respawn else None,
            self.supervisor.detector_death,
            self.scenario.fault_detection,
            error=error,
            expected=self._expected() if error is not None else None,
        )

    def _expected(self) -> dict[str, int]:
        """What the bag of a complete run holds (lock-step: with every latched message sent so far)."""
        if not self.timeline:
            return complete_run(self.scenario, self.namespace, True, True)
        expected = self.player.expected()
        if not self.realtime:
            expected |= self.player.recording.latched()
        return expected

    def _write_host(self, wall: float) -> None:
        node = self.node
        info = {
            "nodes": sorted(self.supervisor.modules),
            "timeline": self.timeline,
            "domain_id": self.domain_id,
            "namespace": self.namespace,
            "ended": self.ended,
            "wall_time": None if math.isnan(wall) else wall,
            "states_seen": node.states_seen if node is not None and not self.timeline else None,
            "recorder_here": self.recorder_here,
            "discovery": {k: os.environ.get(k) for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS")},
        }
        if self.respawn:
            info["restarts"] = self.supervisor.public_restarts()
        write_host(self.out, info)
