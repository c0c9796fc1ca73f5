"""Playing a scenario's timeline through the graph: set-points, faults and the simulator's steps.

Lock-step (:meth:`Timeline.play`): the simulator is run to each event's step
(``dp/sim/run_until``) in chunks the recorder can keep up with, and the event
applied while it is held there. Real time: the simulator runs to the final step
on its own timer and events go out at their wall-clock times. ``--no-timeline``
(:meth:`Timeline.follow`): another host plays; this one follows ``dp/sim/odom``
to the final step. Every wait here has a limit (``dp_bringup.waits``).
"""

from __future__ import annotations

import sys
import time

from dp_bringup.recording import RUN_CHUNK_STEPS, complete_run
from dp_bringup.waits import EXIT_TIMEOUT, RunError
from dp_graph import names

#: ``--respawn``: a service request whose server restarted while it was in flight goes out
#: again this often until a reply says yes (``Timeline.call``).
CALL_RESEND_S = 1.0
#: ``--no-timeline``: how long after the simulator's final step the host keeps its nodes up,
#: so that a recorder on another host still gets the last messages (reliable resends).
LINGER_S = 3.0
#: ``--no-timeline``: with the simulator on another host, the final step counts as reached
#: this long after the scenario's duration has passed since its first step was seen here
#: (odometry lost to a partition would otherwise keep the count short for ever).
FOLLOW_SLACK_S = 2.0
#: Real time: how often the player looks for events due.
TICK_S = 0.1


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


class Timeline:
    def __init__(self, scenario, node, waiter, recording, supervisor, realtime: bool, namespace: str, progress):
        self.scenario = scenario
        self.node = node
        self.waiter = waiter
        self.recording = recording
        self.supervisor = supervisor
        self.realtime = realtime
        self.namespace = namespace
        self.progress = progress
        #: The step the lock-step simulator was last run to.
        self.at = 0

    @property
    def timeout(self) -> float:
        return self.waiter.timeout

    def events(self) -> dict[int, list]:
        """step -> ``[("setpoint", eta) | ("fault", fault), ...]`` of the scenario."""
        events: dict[int, list] = {}
        for k, setpoint in self.scenario.setpoint_schedule():
            events.setdefault(k, []).append(("setpoint", setpoint))
        for k, fault in self.scenario.fault_schedule():
            events.setdefault(k, []).append(("fault", fault))
        return events

    def expected(self) -> dict[str, int]:
        """What the bag of this run holds once complete (see :func:`dp_bringup.recording.complete_run`)."""
        alive = self.supervisor.detector_death is None
        return complete_run(self.scenario, self.namespace, self.realtime, alive)

    def play(self) -> None:
        """The whole timeline, then until the recorder holds every message of it."""
        N = self.scenario.steps
        events = self.events()
        if self.realtime:
            self._play_realtime(events)
            self.recording.hold_all(self.expected())
            return
        self._apply(0, events.get(0, []))
        for k in sorted(k for k in events if 0 < k < N):
            self._run_until(k)
            self._apply(k, events[k])
        self._run_until(N)
        self.recording.hold_all(self.expected())
        self.progress.show(self.scenario.duration, final=True)

    def _run_until(self, k: int) -> None:
        """Step the simulator to ``k`` in chunks the recorder can keep up with.

        The recorder is off the lock-step critical path, so on a loaded host it can
        fall behind. Its publishers keep the last ``contract.QOS_STEP.depth``
        messages per topic; a recorder further behind than that would lose some.
        Before each chunk the run therefore waits until the recorder holds every
        per-step topic to within ``RECORDER_MAX_LAG`` steps of the simulator.
        """
        node = self.node
        timeout = self.timeout + self.scenario.duration * 10
        while self.at < k:
            target = min(k, self.at + RUN_CHUNK_STEPS)
            self.recording.catch_up(self.at)
            future = node.run_until(target)

            def done(future=future):
                self.progress.show(node.recorded_sim_time())
                return future.done()

            self.waiter.wait_for(done, f"the simulator to reach step {target}", timeout=timeout)
            response = future.result()
            if response is None or not response.success:
                raise RunError(
                    f"the simulator refused to run to step {target}: {getattr(response, 'message', 'no response')}"
                )
            self.at = target

    def _apply(self, k: int, events) -> None:
        node = self.node
        t_k = k / self.scenario.control_rate
        for kind, value in events:
            self.recording.hold_latched()
            if kind == "setpoint":
                node.publish_setpoint(value, k)
                self.recording.setpoints_sent += 1
                self.waiter.wait_for(
                    node.setpoint_acknowledged,
                    f"the controller to acknowledge the set-point at t = {t_k} s",
                )
            else:
                self._apply_fault(value, t_k)

    def _apply_fault(self, fault, t_k: float) -> None:
        from dp_interfaces.srv import SetThrusterFault

        node = self.node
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

    def _play_realtime(self, events) -> None:
        """Events at their wall-clock times while the simulator steps to the final step on its own timer.

        The simulator's reply to ``run_until`` must come within the scenario's duration
        and ``--timeout`` s more; past that the run ends (exit 4).
        """
        node = self.node
        pending = sorted(events.items())
        duration = self.scenario.duration
        N = self.scenario.steps
        # Events at t = 0 first, before the first step is taken.
        while pending and pending[0][0] == 0:
            self._apply(*pending.pop(0))
        future = node.run_until(N)
        start = time.monotonic()
        limit = duration + self.timeout
        while not future.done():
            elapsed = time.monotonic() - start
            if elapsed > limit:
                raise RunError(
                    f"timed out after {limit:.0f} s (the duration and --timeout) waiting for the simulator "
                    f"to report the final step {N}",
                    exit_code=EXIT_TIMEOUT,
                )
            while pending and pending[0][0] / self.scenario.control_rate <= elapsed:
                self._apply(*pending.pop(0))
            self.progress.show(min(elapsed, duration))
            self.waiter.wait_for(
                lambda elapsed=elapsed: future.done() or time.monotonic() - start >= elapsed + TICK_S,
                "the next wall-clock tick",
                timeout=TICK_S + 1.0,
            )
        response = future.result()
        if response is None or not response.success:
            raise RunError(f"the simulator refused to run to step {N}: {getattr(response, 'message', 'no response')}")
        for k, evs in pending:  # events on the last step, if the simulator got there first
            self._apply(k, evs)
        self.progress.show(duration, final=True)

    def follow(self, local: set[str], recorder_here: bool) -> None:
        """``--no-timeline``: wait for this host's nodes, then follow the run to its final step.

        The run begins when another host's dp-run starts the simulator; this host
        waits ``--timeout`` s for its first step. It has reached the final step when
        ``N + 1`` states were seen on ``dp/sim/odom``, or, should some be lost to a
        partition (the simulator on another host), ``FOLLOW_SLACK_S`` after the
        scenario's duration from the first. A recorder here then gets every state
        and applied force; then LINGER_S for the other host's recorder.
        """
        node, waiter = self.node, self.waiter
        waiter.wait_for(
            lambda: local <= node.node_names(), f"this host's nodes ({', '.join(sorted(local))}) to come up"
        )
        print(
            f"dp-run: {', '.join(sorted(local))} up; waiting for the timeline host to start the run",
            file=sys.stderr,
            flush=True,
        )
        waiter.wait_for(lambda: node.states_seen > 0, "the run to begin (the timeline host's first step)")
        first = time.monotonic()
        N = self.scenario.steps
        duration = self.scenario.duration
        waiter.wait_for(
            lambda: node.states_seen >= N + 1 or time.monotonic() - first >= duration + FOLLOW_SLACK_S,
            "the final step",
            timeout=self.timeout + duration * 2,
        )
        self.progress.show(duration, final=True)
        if recorder_here:
            self.recording.hold_all(complete_run(self.scenario, self.namespace, True, True))
        waiter.sleep_until(time.monotonic() + LINGER_S, "the linger after the final step")

    def call(self, client, request, what: str, servers: tuple[str, ...] = ()):
        """Call a service and wait for the reply, at most ``--timeout`` s in all.

        With ``--respawn`` a node among ``servers`` (the server and whatever it asks in
        turn) may die while the request is in flight: the reply then never comes, or
        says the server's own call timed out. Once one has restarted, the request,
        idempotent by contract, goes out again every ``CALL_RESEND_S`` until a reply
        says yes: a replacement's service may show as ready before it can hear a
        request, and a request sent then is lost.
        """
        count = self.supervisor.restart_count
        deadline = time.monotonic() + self.timeout
        restarted = False
        reply = None
        while True:
            restarts = count(servers)
            sent = time.monotonic()
            future = client.call_async(request)

            def settled(future=future, restarts=restarts, restarted=restarted, sent=sent):
                if future.done() or count(servers) != restarts:
                    return True
                return (restarted and time.monotonic() - sent > CALL_RESEND_S) or time.monotonic() > deadline

            self.waiter.wait_for(settled, what, timeout=self.timeout + CALL_RESEND_S)
            if not restarted and count(servers) != restarts:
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
                raise RunError(f"timed out after {self.timeout:.0f} s waiting for {what}", exit_code=EXIT_TIMEOUT)
