"""Start node processes and make sure none outlives us: normal end, Ctrl-C/SIGTERM, or a crash."""

from __future__ import annotations

import ctypes
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from dp_bringup.forkserver import ForkedChild, ForkServer

_PR_SET_PDEATHSIG = 1
#: Stopping: how long a process has after SIGTERM, and after SIGKILL, before we go on without it.
TERM_WAIT_S = 2.0
KILL_WAIT_S = 2.0
#: Stopping: how often exits are looked for.
REAP_POLL_S = 0.02


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    # If we are killed outright (SIGKILL), the kernel still ends the children.
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except OSError:
        pass


@dataclass
class NodeProcess:
    name: str
    #: The process: started here (Popen), or forked by the fork server and re-parented here.
    popen: subprocess.Popen | ForkedChild
    log_path: Path
    expected_exit: bool = False
    #: Sent SIGINT already (by :meth:`ProcessGroup.interrupt_all`): a second one could cut its shutdown short.
    interrupted: bool = False

    def tail(self, lines: int = 15) -> str:
        try:
            with self.log_path.open("r", errors="replace") as f:
                return "".join(deque(f, maxlen=lines)).rstrip()
        except OSError:
            return ""


@dataclass
class ProcessGroup:
    """Child processes with their logs; a context manager that always reaps them."""

    log_dir: Path
    env: dict
    processes: list[NodeProcess] = field(default_factory=list)

    def start(
        self,
        name: str,
        argv: list[str],
        append: bool = False,
        stdin_pipe: bool = False,
        expected_exit: bool = False,
        banner: str = "restarted",
    ) -> NodeProcess:
        """Start ``argv`` with its output in ``LOG_DIR/<name>.log`` (appended to: a restart keeps the log).

        ``stdin_pipe``: the child reads a pipe we hold (a warm spare waits on it) instead of /dev/null.
        ``expected_exit``: its exit is no crash (a spare, until it is put to work).
        """
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.log_dir / f"{name}.log"
        with log_path.open("ab" if append else "wb") as log:
            if append:
                log.write(f"\n----- {name} {banner} at {time.strftime('%H:%M:%S')} -----\n".encode())
                log.flush()
            popen = subprocess.Popen(
                argv,
                stdin=subprocess.PIPE if stdin_pipe else subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=self.env,
                start_new_session=True,
                preexec_fn=_die_with_parent,
            )
        proc = NodeProcess(name, popen, log_path, expected_exit=expected_exit)
        self.processes.append(proc)
        return proc

    def start_module(self, name: str, module: str, args: list[str], append: bool = False) -> NodeProcess:
        return self.start(name, [sys.executable, "-m", module, *args], append=append)

    def start_modules(self, modules: dict[str, str], args: list[str]) -> list[NodeProcess]:
        """Every node of ``modules`` (name -> module) as :meth:`start_module` starts it, from one import.

        Through the fork server (``dp_bringup.forkserver``) where it works, each node as its
        own process all the same; a node it cannot fork starts with ``python -m``.
        """
        from dp_bringup.forkserver import ForkServer, enabled

        server = ForkServer.start(sorted(set(modules.values())), self.env) if enabled(self.env) else None
        started = []
        try:
            for name, module in modules.items():
                proc = self._fork(server, name, module, args) if server is not None else None
                started.append(proc or self.start_module(name, module, args))
        finally:
            if server is not None:
                server.close()
        return started

    def _fork(self, server: ForkServer, name: str, module: str, args: list[str]) -> NodeProcess | None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.log_dir / f"{name}.log"
        log_path.write_bytes(b"")
        child = server.fork(module, args, log_path)
        if child is None:
            return None
        proc = NodeProcess(name, child, log_path)
        self.processes.append(proc)
        return proc

    def start_spare(self, name: str, module: str, args: list[str]) -> NodeProcess:
        """A warm spare of node ``name`` (``dp_bringup.spare``): imported, idle until :meth:`activate`."""
        return self.start(
            name,
            [sys.executable, "-m", "dp_bringup.spare", module, *args],
            append=True,
            stdin_pipe=True,
            expected_exit=True,
            banner="warm spare started",
        )

    @staticmethod
    def activate(spare: NodeProcess) -> bool:
        """Turn a waiting spare into its node; False if it is gone (start the node cold then)."""
        from dp_bringup.spare import GO

        if spare.popen.poll() is not None or spare.popen.stdin is None:
            return False
        try:
            spare.popen.stdin.write(f"{GO}\n".encode())
            spare.popen.stdin.flush()
        except (BrokenPipeError, OSError):
            return False
        spare.expected_exit = False
        return True

    def crashed(self, excused=lambda proc: False) -> NodeProcess | None:
        """The first process that has exited while it was meant to run (and that ``excused(proc)`` does not excuse)."""
        for proc in self.processes:
            if not proc.expected_exit and proc.popen.poll() is not None and not excused(proc):
                return proc
        return None

    def stop(self, proc: NodeProcess, timeout: float = 10.0) -> int | None:
        """SIGINT, then SIGTERM, then SIGKILL; always reaped (None only if even SIGKILL did not end it)."""
        self.stop_all(timeout, only=[proc])
        return proc.popen.returncode

    def stop_all(
        self, timeout: float = 10.0, hurry: threading.Event | None = None, only: list[NodeProcess] | None = None
    ) -> list[NodeProcess]:
        """Stop every process at once: SIGINT, then SIGTERM, then SIGKILL; returns those SIGINT did not end.

        All in parallel and each step bounded: ``timeout`` s for SIGINT (the recorder closes
        its bag then), :data:`TERM_WAIT_S` for SIGTERM, :data:`KILL_WAIT_S` for SIGKILL.
        Each signal is followed by SIGCONT, as init systems do: a stopped process
        (SIGSTOP, a debugger) would not act on it. ``hurry`` set (a second Ctrl-C): on
        to the next signal at once.
        """
        procs = self.processes if only is None else only
        for proc in procs:
            proc.expected_exit = True
        live = [p for p in procs if p.popen.poll() is None]
        forced = []
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, TERM_WAIT_S), (signal.SIGKILL, KILL_WAIT_S)):
            if not live:
                break
            if sig != signal.SIGINT:
                forced = forced or list(live)
            for proc in live:
                if sig != signal.SIGINT or not proc.interrupted:
                    _send(proc, sig)
                    _send(proc, signal.SIGCONT)
            live = _wait_all(live, wait, None if sig == signal.SIGKILL else hurry)
        return forced

    def interrupt_all(self) -> None:
        """SIGINT (and SIGCONT) to every live process, without waiting: they begin to end while we do other work."""
        for proc in self.processes:
            proc.expected_exit = True
            if proc.popen.poll() is None and not proc.interrupted:
                _send(proc, signal.SIGINT)
                _send(proc, signal.SIGCONT)
                proc.interrupted = True

    def kill_all(self) -> None:
        """SIGKILL to every live process, without waiting (the last resort of an exit that must happen now)."""
        for proc in self.processes:
            if proc.popen.poll() is None:
                _send(proc, signal.SIGKILL)

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc) -> None:
        self.stop_all()


def _send(proc: NodeProcess, sig: int) -> None:
    try:
        proc.popen.send_signal(sig)
    except ProcessLookupError:
        pass


def _wait_all(procs: list[NodeProcess], timeout: float, hurry: threading.Event | None) -> list[NodeProcess]:
    """Reap what exits within ``timeout`` s (less if ``hurry`` is set); the processes still running."""
    deadline = time.monotonic() + timeout
    pause = threading.Event()
    live = [p for p in procs if p.popen.poll() is None]
    while live and time.monotonic() < deadline and not (hurry is not None and hurry.is_set()):
        pause.wait(REAP_POLL_S)
        live = [p for p in live if p.popen.poll() is None]
    return live
