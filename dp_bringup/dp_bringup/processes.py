"""Start node processes and make sure none outlives us: normal end, Ctrl-C/SIGTERM, or a crash."""

from __future__ import annotations

import ctypes
import signal
import subprocess
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    # If we are killed outright (SIGKILL), the kernel still ends the children.
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except OSError:
        pass


@dataclass
class NodeProcess:
    name: str
    popen: subprocess.Popen
    log_path: Path
    expected_exit: bool = False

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
        """SIGINT, then SIGTERM, then SIGKILL; always reaped."""
        proc.expected_exit = True
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 3.0), (signal.SIGKILL, 5.0)):
            if proc.popen.poll() is not None:
                break
            try:
                proc.popen.send_signal(sig)
            except ProcessLookupError:
                break
            try:
                proc.popen.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        return proc.popen.wait()

    def stop_all(self, timeout: float = 10.0) -> None:
        for proc in self.processes:
            proc.expected_exit = True
            if proc.popen.poll() is None:
                try:
                    proc.popen.send_signal(signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout
        for proc in self.processes:
            try:
                proc.popen.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.stop(proc, timeout=0.0)

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc) -> None:
        self.stop_all()
