"""``python -m dp_bringup.forkserver ROOM``: start a graph's node processes from one import.

Every node process imports the same things before it can run: Python, numpy,
rclpy, the message packages and the project, about 0.6 CPU-s each, most of a
short run's start-up on a small host. ``dp-run`` starts this fork server
first: it imports every node module once, then forks one child per node on
request. A child is the node's process exactly as ``python -m MODULE ARGS``
would have been, minus the imports:

- **dp-run's own child.** The server forks twice and the middle process
  exits, so the node is re-parented to ``dp-run``, which has made itself the
  child subreaper (``PR_SET_CHILD_SUBREAPER``). ``dp-run`` reaps it, reads its
  exit code and signals it as it does a process it started itself
  (:class:`ForkedChild`).
- **Its own session**, with SIGKILL as its parent-death signal once it is
  ``dp-run``'s: if ``dp-run`` is killed outright, the kernel still ends it.
- **Its command line** is the node's (``python -m MODULE ARGS``), written over
  the server's, which reserves the room for it (``ROOM``, blanks): ``ps``,
  ``pgrep -f`` and ``/proc/PID/cmdline`` name the node's module.
- **Its output** goes to the node's log; its stdin is ``/dev/null``.
- **It runs** ``MODULE.main(argv)`` and exits with its code, as ``python -m``
  would: its other threads joined, ``atexit`` handlers run, output flushed.
  It skips the interpreter's teardown, which would free, object by object,
  memory that the process's end frees anyway, and would copy most pages it
  shares with the server to do so (about 0.15 CPU-s per node).

The server freezes its objects out of the garbage collector before each fork
(``gc.freeze``), so that a node's collections leave the pages it shares with
the server untouched.

Forking is safe because nothing here has started DDS: the server imports,
and never calls ``rclpy.init``. The protocol is JSON lines: first the modules
to import (``{"import": [...]}``) on stdin, then one request per node
(``{"module", "args", "log", "parent"}``), each answered on stdout
(``{"pid"}`` or ``{"error"}``); end of stdin ends the server, which exits as
a node does, without the teardown of all it imported. The modules come on
stdin, not in the command line, so that only a node's own command line names
its module (``pgrep -f``). A module that
fails to import is reported, not forked: ``dp-run`` starts that node with
``python -m`` instead, so that its log shows the error.

``DP_FORK_SERVER=0`` in the environment turns the server off (every node
then starts with ``python -m``), to compare the two.
"""

from __future__ import annotations

import atexit
import ctypes
import gc
import importlib
import json
import os
import select
import signal
import subprocess
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import NoReturn

_PR_SET_PDEATHSIG = 1
_PR_SET_CHILD_SUBREAPER = 36
#: Bytes of command line the server reserves for a node's (``ROOM``); a longer one keeps the server's.
CMDLINE_ROOM = 4096
#: How long a fork may take to answer before dp-run gives up on the server and starts the rest cold.
ANSWER_TIMEOUT_S = 30.0
#: How long a forked node waits to be re-parented to dp-run (the middle process exits at once).
REPARENT_TIMEOUT_S = 5.0
#: The environment variable that turns the server off ("0").
ENV_SWITCH = "DP_FORK_SERVER"


def _libc():
    return ctypes.CDLL("libc.so.6", use_errno=True)


def enabled(env: dict) -> bool:
    """Whether ``dp-run`` starts its nodes through the server: on Linux, unless ``DP_FORK_SERVER=0``."""
    return sys.platform.startswith("linux") and env.get(ENV_SWITCH, "1") != "0"


def become_subreaper() -> bool:
    """Make this process the child subreaper: orphaned descendants (the forked nodes) become its children."""
    try:
        return _libc().prctl(_PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0
    except OSError:
        return False


# ---------------------------------------------------------------- dp-run's side


class ForkedChild:
    """A node forked by the server and re-parented to this process: the part of ``subprocess.Popen`` dp-run uses."""

    def __init__(self, pid: int):
        self.pid = pid
        self.returncode: int | None = None
        self.stdin = None
        self._lock = threading.Lock()

    def poll(self) -> int | None:
        with self._lock:
            if self.returncode is None:
                try:
                    pid, status = os.waitpid(self.pid, os.WNOHANG)
                except ChildProcessError:  # not ours to reap (cannot happen once re-parented): call it killed
                    self.returncode = -signal.SIGKILL
                else:
                    if pid:
                        self.returncode = os.waitstatus_to_exitcode(status)
            return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            os.kill(self.pid, sig)


class ForkServer:
    """The running server, as dp-run holds it: :meth:`fork` a node, :meth:`close` when all are started."""

    def __init__(self, popen: subprocess.Popen):
        self.popen = popen

    @classmethod
    def start(cls, modules, env: dict) -> ForkServer | None:
        """The server with ``modules`` imported, or None where it cannot work (dp-run then starts nodes cold)."""
        if not become_subreaper():
            return None
        popen = subprocess.Popen(
            [sys.executable, "-m", __name__, " " * CMDLINE_ROOM],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
            start_new_session=True,
            preexec_fn=_die_with_parent,
        )
        server = cls(popen)
        if not server._send({"import": list(modules)}):
            server.close(kill=True)
            return None
        return server

    def _send(self, message: dict) -> bool:
        try:
            self.popen.stdin.write((json.dumps(message) + "\n").encode())  # type: ignore[union-attr]
            self.popen.stdin.flush()  # type: ignore[union-attr]
        except (OSError, ValueError):
            return False
        return True

    def fork(self, module: str, args: list[str], log: Path) -> ForkedChild | None:
        """Fork the node ``python -m module args`` with its output appended to ``log``; None if it could not be."""
        if self.popen.poll() is not None:
            return None
        request = {"module": module, "args": list(args), "log": str(log), "parent": os.getpid()}
        try:
            answer = self._answer() if self._send(request) else None
        except (OSError, ValueError):
            answer = None
        if answer is None:  # silent or gone: the rest start cold
            self.close(kill=True)
            return None
        if "pid" not in answer:
            return None
        return ForkedChild(int(answer["pid"]))

    def _answer(self) -> dict | None:
        out = self.popen.stdout
        ready, _, _ = select.select([out], [], [], ANSWER_TIMEOUT_S)
        line = out.readline() if ready else b""  # type: ignore[union-attr]
        return json.loads(line) if line else None

    def close(self, kill: bool = False) -> None:
        """End the server (end of its stdin; SIGKILL if ``kill`` or if it does not go) and reap it."""
        if kill and self.popen.poll() is None:
            self.popen.kill()
        for stream in (self.popen.stdin, self.popen.stdout):
            try:
                stream.close()  # type: ignore[union-attr]
            except OSError:
                pass
        try:
            self.popen.wait(ANSWER_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            self.popen.wait()


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    try:
        _libc().prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except OSError:
        pass


# ---------------------------------------------------------------- the server


def set_cmdline(argv: list[str]) -> bool:
    """Write ``argv`` over this process's command line (``/proc/self/cmdline``) if it fits in the room it has."""
    try:
        fields = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        start, end = int(fields[45]), int(fields[46])  # arg_start, arg_end: fields 48 and 49 of stat(5)
    except (OSError, IndexError, ValueError):
        return False
    data = b"\0".join(a.encode() for a in argv) + b"\0"
    room = end - start
    if len(data) > room:
        return False
    ctypes.memmove(start, data, len(data))
    ctypes.memset(start + len(data), 0, room - len(data))
    return True


def _become_node(request: dict) -> None:
    """In the forked node: own session, re-parented to dp-run and dying with it, output to the log."""
    os.setsid()
    parent = int(request["parent"])
    deadline = time.monotonic() + REPARENT_TIMEOUT_S
    while os.getppid() != parent:  # the middle process is exiting
        if time.monotonic() > deadline:
            os._exit(1)
        time.sleep(0.001)
    _libc().prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # dp-run ended before the signal was armed
        os._exit(1)
    log = os.open(request["log"], os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.dup2(log, 1)
    os.dup2(log, 2)
    os.closerange(3, os.sysconf("SC_OPEN_MAX") if os.sysconf("SC_OPEN_MAX") > 0 else 1024)
    sys.stdin = open(os.devnull, encoding="utf-8")  # not the server's pipe, nor what it had read ahead
    set_cmdline([sys.executable, "-m", request["module"], *request["args"]])
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    gc.enable()


def _fork_node(request: dict) -> int | None:
    """Fork twice; in the parent, the node's PID once it is dp-run's child. In the node, None."""
    read, write = os.pipe()
    sys.stdout.flush()
    sys.stderr.flush()
    gc.freeze()  # what the server holds is never garbage: out of every collection in the node
    middle = os.fork()
    if middle == 0:
        node = -1
        try:
            os.close(read)
            node = os.fork()
            if node > 0:
                os.write(write, f"{node}\n".encode())
        finally:
            if node != 0:  # the middle process, whatever happened: never back into the server's loop
                os._exit(0)  # its node is re-parented to dp-run, the subreaper
        os.close(write)
        _become_node(request)
        return None
    os.close(write)
    with os.fdopen(read, "rb") as pipe:
        line = pipe.readline()
    os.waitpid(middle, 0)
    return int(line) if line.strip() else -1


def _load_type_support() -> None:
    """Load the C type support of every message and service type imported so far (rclpy, the nodes).

    A node would load each when it makes its first publisher, subscription or
    service of that type: shared libraries and their Python bindings, loaded
    once here for every child. This loads libraries only; no DDS entity exists.
    """
    try:
        from rclpy.type_support import check_for_type_support
    except ImportError:
        return
    for name, module in list(sys.modules.items()):
        parts = name.split(".")
        if len(parts) != 3 or parts[1] not in ("msg", "srv", "action") or not parts[2].startswith("_"):
            continue
        for value in list(vars(module).values()):
            if isinstance(value, type) and hasattr(type(value), "_TYPE_SUPPORT"):
                try:
                    check_for_type_support(value)
                except Exception:  # noqa: BLE001 - the node loads it itself then, and reports what fails
                    pass


def serve() -> tuple[str, list[str]] | None:
    """Import the modules named first, then fork on request; in a forked node, ``(module, args)``; None at the end."""
    first = sys.stdin.buffer.readline()
    if not first:
        return None
    gc.disable()  # the imports make no garbage worth collecting; the nodes collect their own
    imported, errors = {}, {}
    for name in json.loads(first)["import"]:
        try:
            imported[name] = importlib.import_module(name)
        except BaseException:  # noqa: BLE001 - told to dp-run, which starts that node cold
            errors[name] = traceback.format_exc(limit=1).strip().splitlines()[-1]
    _load_type_support()
    for line in sys.stdin.buffer:
        request = json.loads(line)
        module = request["module"]
        if module not in imported:
            answer = {"error": errors.get(module, f"{module} was not imported")}
        else:
            pid = _fork_node(request)
            if pid is None:
                return module, list(request["args"])
            answer = {"pid": pid} if pid > 0 else {"error": "the fork gave no PID"}
        sys.stdout.write(json.dumps(answer) + "\n")
        sys.stdout.flush()
    return None


def run_node(module_name: str, args: list[str]) -> int:
    """What ``python -m MODULE ARGS`` runs: ``MODULE.main(argv)``."""
    module = sys.modules[module_name]
    sys.argv = [module.__file__ or module_name, *args]
    return module.main(sys.argv)


def exit_status(code: object) -> int:
    """The exit status of ``sys.exit(code)``: None is 0, an int itself, anything else printed and 1."""
    if code is None:
        return 0
    if isinstance(code, int):
        return code
    print(code, file=sys.stderr)
    return 1


def leave(code: object) -> NoReturn:
    """End a forked node with ``sys.exit(code)``'s status, doing what an interpreter's exit does that matters.

    Non-daemon threads are joined, the ``atexit`` handlers run (``logging``,
    ``weakref.finalize``) and stdio is flushed; then ``os._exit``, without the
    teardown of every module and object the node shares with the server.
    """
    status = exit_status(code)
    for thread in threading.enumerate():
        if thread is not threading.main_thread() and not thread.daemon:
            thread.join()
    atexit._run_exitfuncs()  # what the interpreter's exit runs (CPython's own hook)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(status)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        print("usage: python -m dp_bringup.forkserver ROOM  (dp-run starts it)", file=sys.stderr)
        return 2
    # dp-run's Ctrl-C and SIGTERM reach the nodes, not us: we end with our stdin.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    node = serve()
    if node is None:  # every node started: no teardown of all it imported, which dp-run would wait for
        leave(0)
    # Any other exception (a Ctrl-C before the node's own handlers, a bug) ends the node as
    # python -m would: the interpreter prints it and exits.
    try:
        code: object = run_node(*node)
    except SystemExit as exc:
        code = exc.code
    leave(code)


if __name__ == "__main__":
    sys.exit(main())
