"""dp-run's exit codes, the error that carries one, and the one way it waits: a predicate with a limit.

Every wait of a run goes through :meth:`Waiter.wait_for`: it polls, checks that
no node died on each poll (``check``), and ends with :class:`RunError` (exit 4)
past its limit. A loop of waits has a limit of its own (a deadline it passes to
each), so no run waits without a bound.
"""

from __future__ import annotations

import threading
import time

#: The run completed and its summary is written.
EXIT_OK = 0
#: Bad arguments or scenario: nothing was started.
EXIT_USAGE = 2
#: A node died during the run (or kept dying under ``--respawn``).
EXIT_NODE_DIED = 3
#: A graph event did not come in time (the graph matched, a reply, an acknowledgement).
EXIT_TIMEOUT = 4
#: The run finished but its bag cannot be analysed.
EXIT_BAD_BAG = 5
#: The run completed but the fault detector died during it.
EXIT_DETECTOR_DIED = 6
#: The recorder did not hold every message within ``--record-timeout``: the run ended there, its
#: bag is closed but short, and ``summary.json`` lists the short topics (``incomplete``).
EXIT_INCOMPLETE = 7
#: Interrupted (SIGINT or SIGTERM): every node stopped, no summary.
EXIT_INTERRUPTED = 130

#: How often a wait looks at its predicate (and at the node processes).
POLL_S = 0.01
#: How often the start-up wait asks DDS for the whole graph: each look lists every endpoint of
#: every topic (milliseconds of CPU), while the nodes it waits for need both cores to start.
GRAPH_POLL_S = 0.05


class RunError(RuntimeError):
    """The run could not complete; ``exit_code`` says why (see the ``EXIT_*`` codes)."""

    def __init__(self, message: str, exit_code: int = EXIT_NODE_DIED):
        super().__init__(message)
        self.exit_code = exit_code


class RecordingIncomplete(RunError):
    """The recorder did not hold what a wait asked for in time.

    ``expected``: resolved topic -> messages the wait asked for; ``reported``: the
    recorder's last counts; ``waited_s``: how long it waited.
    """

    def __init__(self, message: str, expected: dict[str, int], reported: dict[str, int], waited_s: float):
        super().__init__(message, EXIT_INCOMPLETE)
        self.expected = dict(expected)
        self.reported = dict(reported)
        self.waited_s = waited_s


class Waiter:
    """Waits with a limit, failing fast when ``check()`` raises (a node died)."""

    def __init__(self, timeout: float, check=lambda: None):
        #: ``--timeout``: the limit of a wait that names none.
        self.timeout = timeout
        self.check = check
        self._event = threading.Event()

    def wait_for(self, predicate, what: str, timeout: float | None = None, poll: float = POLL_S) -> None:
        """Until ``predicate()`` holds, asked every ``poll`` s; RunError (exit 4) after ``timeout`` s (default ``--timeout``)."""
        limit = self.timeout if timeout is None else timeout
        deadline = time.monotonic() + limit
        while not predicate():
            self.check()
            # Asked again past the deadline: check() may itself take long (it restarts a dead node
            # under --respawn), and a condition that came true meanwhile is no timeout.
            if time.monotonic() > deadline and not predicate():
                raise RunError(f"timed out after {limit:.0f} s waiting for {what}", exit_code=EXIT_TIMEOUT)
            self._event.wait(poll)

    def sleep_until(self, deadline: float, what: str) -> None:
        """Until ``time.monotonic()`` passes ``deadline`` (nodes still checked)."""
        self.wait_for(lambda: time.monotonic() >= deadline, what, timeout=max(0.0, deadline - time.monotonic()) + 1.0)
