"""What dp-run asks of the recorder, and how long it waits for it.

The recorder publishes its counts per topic (``dp/recorder/status``); the run
waits on them: in lock-step before each chunk of steps (back-pressure: the
recorder at most :data:`RECORDER_MAX_LAG` steps behind) and before each event
(every latched message held), and at the end of any run until the bag holds
every message of it. Each of these waits ends after ``--record-timeout`` s with
:class:`~dp_bringup.waits.RecordingIncomplete` (exit 7): the run stops there,
and its summary lists the topics the bag is short of.
"""

from __future__ import annotations

import time

from dp_bringup.waits import EXIT_TIMEOUT, RecordingIncomplete, RunError
from dp_graph import contract, names

#: Lock-step runs go to the next event in chunks of at most this many steps ...
RUN_CHUNK_STEPS = 200
#: ... each started only once the recorder is at most this many steps behind:
#: together well inside the step topics' publisher depth (contract.QOS_STEP).
RECORDER_MAX_LAG = 400
assert RUN_CHUNK_STEPS + RECORDER_MAX_LAG < contract.QOS_STEP.depth


def complete_run(scenario, namespace: str, realtime: bool, detector_alive: bool) -> dict[str, int]:
    """Resolved topic -> messages the bag of a complete run holds at least (the latched ones aside).

    Real time: every step's state and applied force (the control topics may carry
    one more, or fewer across a partition). Lock-step: every per-step and per-state
    topic, and the detector's status while it lived.
    """
    N = scenario.steps
    if realtime:
        return {
            names.resolve(names.TOPIC_SIM_ODOM, namespace): N + 1,
            names.resolve(names.TOPIC_SIM_FORCE, namespace): N,
        }
    expected = {names.resolve(t, namespace): N for t in names.PER_STEP_TOPICS} | {
        names.resolve(t, namespace): N + 1 for t in names.PER_STATE_TOPICS
    }
    if scenario.fault_detection and detector_alive:
        expected[names.resolve(names.TOPIC_FDI_STATUS, namespace)] = N
    return expected


class Recording:
    """The recorder's side of a run, seen through the runner node's copy of its counts."""

    def __init__(self, node, waiter, namespace: str, realtime: bool, timeout: float):
        self.node = node
        self.waiter = waiter
        self.namespace = namespace
        self.realtime = realtime
        #: ``--record-timeout``: the limit of every wait on the recorder.
        self.timeout = timeout
        #: Set-points published so far (each must be in the bag, with its acknowledgement).
        self.setpoints_sent = 0

    def latched(self) -> dict[str, int]:
        """What the recorder must hold of the latched topics: every set-point sent, its
        acknowledgement, and every health message dp-run has seen."""
        sent = {
            names.resolve(t, self.namespace): self.setpoints_sent
            for t in (names.TOPIC_SETPOINT, names.TOPIC_SETPOINT_ACTIVE)
        }
        return sent | self.node.latched_seen()

    def hold_latched(self) -> None:
        """Lock-step: the next event only once the recorder holds every latched message so far.

        Those publishers keep one message (the state, for late joiners), so a recorder still
        behind on one would lose it to the next. Real time does not wait: events keep their
        wall-clock times, whatever the recorder does.
        """
        if not self.realtime:
            self.wait(self.latched(), "the recorder to hold every latched message")

    def catch_up(self, at: int) -> None:
        """Lock-step, before a chunk of steps from ``at``: the recorder within RECORDER_MAX_LAG steps of it."""
        floor = {names.resolve(t, self.namespace): at - RECORDER_MAX_LAG for t in names.PER_STEP_TOPICS}
        self.wait(floor, f"the recorder to catch up with step {at}")

    def hold_all(self, expected: dict[str, int]) -> None:
        """The run's end: the bag holds ``expected`` (and, lock-step, every latched message)."""
        if not self.realtime:
            # Lock-step promises the whole run in the bag; real time records what arrived (a
            # partition or a restart can re-deliver a latched message to one reader only).
            expected = expected | self.latched()
        self.wait(expected, "the recorder to hold every message")

    def wait(self, expected: dict[str, int], what: str) -> None:
        """Until the recorder holds ``expected``; RecordingIncomplete past ``--record-timeout``."""
        start = time.monotonic()
        try:
            self.waiter.wait_for(lambda: self.node.recorded_at_least(expected), what, timeout=self.timeout)
        except RunError as exc:
            if exc.exit_code != EXIT_TIMEOUT:
                raise  # a node died while we waited: that is the run's end, not the recorder's
            counts = dict(self.node.counts)
            short = ", ".join(f"{t} {counts.get(t, 0)} of {n}" for t, n in expected.items() if counts.get(t, 0) < n)
            raise RecordingIncomplete(
                f"{exc} (short: {short})", expected, counts, waited_s=time.monotonic() - start
            ) from None
