"""Ctrl-C and SIGTERM during a run: they end it within seconds, whatever the graph or the link does.

The first signal raises KeyboardInterrupt in the main thread (the run then stops
every node, briefly: see ``STOP_INTERRUPTED_S`` in :mod:`dp_bringup.runner`), unless
the run is already stopping (:meth:`Interrupts.shielded`), where an exception
would cut the stop short and leave nodes behind. Python runs signal handlers only
between the main thread's bytecodes, so a main thread stuck in a C call (a DDS
call waiting on a congested link) would never see one: a thread of ours learns
of every signal from the wake-up fd as it arrives, sets :attr:`Interrupts.again`
on the second, and :data:`FORCE_AFTER_S` after the first (or at once on the
third) kills every node process by PID and ends dp-run with exit 130.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading

from dp_bringup.waits import EXIT_INTERRUPTED

#: After the first signal, dp-run is ended by force if it has not ended by itself in this many seconds.
FORCE_AFTER_S = 15.0
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupts:
    """A context manager for the run: installs the handlers and the watcher thread, restores them on exit."""

    def __init__(self, on_force=lambda: None, force_after: float = FORCE_AFTER_S):
        #: Called by the watcher before it ends the process by force (kill the node processes).
        self.on_force = on_force
        self.force_after = force_after
        #: Signals received so far.
        self.count = 0
        #: Set on the first signal.
        self.first = threading.Event()
        #: Set on the second signal: stop without waiting for anyone.
        self.again = threading.Event()
        self._shielded = False
        self._raised = False
        self._timer: threading.Timer | None = None
        self._previous: dict = {}
        self._pipe: tuple[int, int] | None = None
        self._old_fd = -1

    def __enter__(self) -> Interrupts:
        self._pipe = os.pipe()
        os.set_blocking(self._pipe[1], False)
        self._previous = {sig: signal.signal(sig, self._handler) for sig in SIGNALS}
        self._old_fd = signal.set_wakeup_fd(self._pipe[1], warn_on_full_buffer=False)
        threading.Thread(target=self._watch, args=(self._pipe[0],), name="dp_run-signals", daemon=True).start()
        return self

    def __exit__(self, *exc) -> None:
        signal.set_wakeup_fd(self._old_fd)
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        os.close(self._pipe[1])  # the watcher reads end of file and ends
        # An armed force timer stays armed: an interrupted dp-run must end, also if its exit hangs.

    @contextlib.contextmanager
    def shielded(self):
        """While the run stops its nodes: a signal hurries the stop instead of raising in the middle of it."""
        self._shielded = True
        try:
            yield
        finally:
            self._shielded = False

    @property
    def interrupted(self) -> bool:
        return self.first.is_set() or self._raised

    def _handler(self, signum, frame) -> None:
        if self._shielded or self._raised:
            return  # the watcher has counted it: the stop hurries, or the force timer ends the process
        self._raised = True
        raise KeyboardInterrupt

    def _watch(self, fd: int) -> None:
        while True:
            try:
                data = os.read(fd, 64)
            except OSError:
                return
            if not data:
                os.close(fd)
                return
            for _ in data:
                self._received()

    def _received(self) -> None:
        self.count += 1
        if self.count == 1:
            self.first.set()
            self._timer = threading.Timer(self.force_after, self._force)
            self._timer.daemon = True
            self._timer.start()
        elif self.count == 2:
            self.again.set()
        else:
            self._force()

    def _force(self) -> None:
        try:
            self.on_force()
            print("\ndp-run: interrupted and still not ended: killed every node process", file=sys.stderr)
            sys.stderr.flush()
            sys.stdout.flush()
        finally:
            os._exit(EXIT_INTERRUPTED)
