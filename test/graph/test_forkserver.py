"""The fork server that dp-run starts its nodes from (``dp_bringup.forkserver``), with probe modules for nodes.

A host process stands in for dp-run: it starts the probes through
``ProcessGroup.start_modules`` and answers on its stdin. A forked node must be
what ``python -m MODULE ARGS`` would have been: the host's own child, with the
module's command line, its output in its log, its exit code seen by the host,
and gone when the host is killed outright.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from .helpers import alive, children_of, wait_until

PROBE = """
import os, signal, sys

def main(argv):
    server = getattr(sys.modules["__main__"].__spec__, "name", "") == "dp_bringup.forkserver"
    print("probe", "forked" if server else "exec", " ".join(argv[1:]), flush=True)
    signal.signal(signal.SIGINT, lambda *_: sys.exit(0))
    while True:
        signal.pause()

if __name__ == "__main__":
    sys.exit(main(sys.argv))
"""

HOST = """
import json, os, sys
from pathlib import Path
from dp_bringup.processes import ProcessGroup
group = ProcessGroup(Path(sys.argv[1]), dict(os.environ))
procs = group.start_modules(json.loads(sys.argv[2]), ["--ros-args", "-p", "x:=1"])
print(json.dumps({p.name: p.popen.pid for p in procs}), flush=True)
sys.stdin.readline()
group.stop_all(timeout=5.0)
print(json.dumps({p.name: p.popen.returncode for p in procs}), flush=True)
"""

NODES = {"a": "fs_probe", "b": "fs_probe_missing"}


@pytest.fixture
def host(tmp_path):
    (tmp_path / "fs_probe.py").write_text(PROBE)
    started = []

    def start(env_extra=None, nodes=NODES):
        env = dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
        env.update(env_extra or {})
        proc = subprocess.Popen(
            [sys.executable, "-c", HOST, str(tmp_path / "logs"), json.dumps(nodes)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
            cwd=tmp_path,
        )
        started.append(proc)
        pids = json.loads(proc.stdout.readline())
        return proc, pids

    yield start
    for proc in started:
        for pid in children_of(proc.pid):
            os.kill(pid, signal.SIGKILL)
        proc.kill()
        proc.wait()


def cmdline(pid: int) -> list[str]:
    return [a.decode() for a in Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0") if a]


def test_a_forked_node_is_the_runners_child_with_its_own_command_line_log_and_exit_code(host, tmp_path):
    proc, pids = host()
    logs = tmp_path / "logs"
    wait_until(lambda: (logs / "a.log").read_text().startswith("probe"), 30, "the probe's first line")
    assert pids["a"] in children_of(proc.pid)
    assert cmdline(pids["a"]) == [sys.executable, "-m", "fs_probe", "--ros-args", "-p", "x:=1"]
    assert (logs / "a.log").read_text() == "probe forked --ros-args -p x:=1\n"
    # A module the server could not import starts with python -m, and its log says why it failed.
    wait_until(lambda: "No module named fs_probe_missing" in (logs / "b.log").read_text(), 30, "b's error")
    # Its interpreter exits just after it prints that: a stop before then would end it with SIGINT instead.
    wait_until(lambda: not alive(pids["b"]), 30, "b's exit")
    proc.stdin.write("stop\n")
    proc.stdin.flush()
    assert json.loads(proc.stdout.readline()) == {"a": 0, "b": 1}


def test_an_exit_code_and_a_death_by_signal_reach_the_runner(host, tmp_path):
    (tmp_path / "fs_probe_exit.py").write_text("def main(argv):\n    return 7\n")
    proc, pids = host(nodes={"a": "fs_probe", "c": "fs_probe_exit"})
    wait_until(lambda: not alive(pids["c"]), 30, "c to exit")
    os.kill(pids["a"], signal.SIGTERM)
    wait_until(lambda: not alive(pids["a"]), 30, "a to die")
    proc.stdin.write("stop\n")
    proc.stdin.flush()
    assert json.loads(proc.stdout.readline()) == {"a": -signal.SIGTERM, "c": 7}


ENDING = """
import atexit, sys, threading, time

def main(argv):
    atexit.register(lambda: print("atexit ran", flush=True))
    # A non-daemon thread still working when main returns: the exit waits for it, as python -m's does.
    threading.Thread(target=lambda: (time.sleep(0.2), print("thread finished", flush=True))).start()
    sys.stdout.write("unflushed")  # no newline, no flush: the exit flushes it
    sys.exit("a message for stderr")
"""


def test_a_forked_node_ends_as_python_m_would(host, tmp_path):
    """Threads joined, atexit run, output flushed, and sys.exit(str)'s message and status 1."""
    (tmp_path / "fs_probe_ending.py").write_text(ENDING)
    proc, pids = host(nodes={"e": "fs_probe_ending"})
    wait_until(lambda: not alive(pids["e"]), 30, "e to exit")
    proc.stdin.write("stop\n")
    proc.stdin.flush()
    assert json.loads(proc.stdout.readline()) == {"e": 1}
    log = (tmp_path / "logs" / "e.log").read_text()
    assert "thread finished" in log and "atexit ran" in log and "unflushed" in log and "a message for stderr" in log
    assert log.index("thread finished") < log.index("atexit ran")


def test_forked_nodes_die_with_their_runner(host):
    proc, pids = host(nodes={"a": "fs_probe", "c": "fs_probe"})
    assert set(pids.values()) <= set(children_of(proc.pid))
    proc.kill()
    proc.wait()
    wait_until(lambda: not any(alive(p) for p in pids.values()), 30, "the nodes to end with their runner")


def test_the_switch_starts_every_node_with_python_m(host, tmp_path):
    proc, pids = host(env_extra={"DP_FORK_SERVER": "0"}, nodes={"a": "fs_probe"})
    logs = tmp_path / "logs"
    wait_until(lambda: (logs / "a.log").read_text().startswith("probe"), 30, "the probe's first line")
    assert (logs / "a.log").read_text() == "probe exec --ros-args -p x:=1\n"
    assert pids["a"] in children_of(proc.pid)
