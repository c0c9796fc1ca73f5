"""Starting, watching and reaping real node processes, for the graph tests."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


def children_of(pid: int) -> list[int]:
    """Live processes whose parent is ``pid``."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid and fields[0] not in ("Z", "X"):
            out.append(int(entry.name))
    return out


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def wait_until(predicate, timeout: float, what: str, poll: float = 0.02):
    """Wait for ``predicate()`` to be truthy; fail the test with ``what`` on time-out."""
    deadline = time.monotonic() + timeout
    event = threading.Event()
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        event.wait(poll)


class Processes:
    """Every process a test starts, and the node processes those start; all reaped at teardown."""

    def __init__(self):
        self.popens: list[subprocess.Popen] = []
        self.known_children: set[int] = set()

    def start(self, argv, **kwargs) -> subprocess.Popen:
        kwargs.setdefault("stdout", subprocess.PIPE)
        kwargs.setdefault("stderr", subprocess.PIPE)
        kwargs.setdefault("text", True)
        popen = subprocess.Popen([str(a) for a in argv], stdin=subprocess.DEVNULL, **kwargs)
        self.popens.append(popen)
        return popen

    def track_children(self, popen: subprocess.Popen) -> list[int]:
        pids = children_of(popen.pid)
        self.known_children.update(pids)
        return pids

    def reap(self) -> list[int]:
        """Stop everything; return the PIDs that were still alive and had to be killed."""
        leftovers = []
        for popen in self.popens:
            self.known_children.update(children_of(popen.pid))
            if popen.poll() is None:
                popen.send_signal(signal.SIGINT)
        for popen in self.popens:
            try:
                popen.communicate(timeout=20)
            except subprocess.TimeoutExpired:
                popen.kill()
                popen.communicate()
        for pid in self.known_children:
            if alive(pid):
                leftovers.append(pid)
                os.kill(pid, signal.SIGKILL)
        return leftovers


def write_scenario(path: Path, **overrides) -> Path:
    """A scenario file with the paper's vehicle and gains; ``overrides`` replace top-level keys."""
    data = {
        "name": path.stem,
        "duration": 20.0,
        "control_rate": 20.0,
        "sim_substeps": 10,
        "anti_windup": True,
        "current": {"speed": 0.3, "direction_deg": 30.0},
        "initial": {"n": 0.0, "e": 0.0, "psi_deg": 0.0},
        "setpoints": [{"t": 0.0, "n": 0.0, "e": 0.0, "psi_deg": 0.0}],
        "vehicle": str(REPO / "config" / "vehicle.yaml"),
        "controller": str(REPO / "config" / "controller.yaml"),
    }
    data.update(overrides)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def dp_run(procs: Processes, scenario: Path, out: Path, domain_id: int, *extra) -> subprocess.Popen:
    return procs.start([BIN / "dp-run", scenario, "--out", out, "--domain-id", domain_id, "--no-progress", *extra])


class SpunNode:
    """An rclpy node of its own context in the test process, spun by an executor in a thread.

    Subclasses build their publishers, subscriptions and clients on ``self.node``
    and then call :meth:`spin`; :meth:`close` ends it all, even a spin that
    missed the executor's shutdown.
    """

    def __init__(self, domain_id: int, name: str):
        import rclpy
        from rclpy.context import Context

        self.rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = None
        self.thread = None

    def spin(self) -> None:
        from rclpy.executors import SingleThreadedExecutor

        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - the context shut down under the spin (see close)
            pass

    def close(self) -> None:
        if self.executor is not None:
            self.executor.shutdown(timeout_sec=2.0)
            self.thread.join(timeout=5.0)
            if self.thread.is_alive():
                # A spin that missed the executor's shutdown (seen on a loaded machine): shutting the
                # context down ends it; destroying the node under a live spin would block for ever.
                self.rclpy.shutdown(context=self.context)
                self.thread.join(timeout=10.0)
        self.node.destroy_node()
        if self.context.ok():
            self.rclpy.shutdown(context=self.context)


class Probe(SpunNode):
    """An rclpy node in the test process, spun in a thread, that collects messages per topic."""

    def __init__(self, domain_id: int, topics: dict):
        from dp_graph import ros

        super().__init__(domain_id, "test_probe")
        self.messages: dict[str, list] = {t: [] for t in topics}
        self.lock = threading.Lock()
        for topic, spec in topics.items():
            # A type (transient-local, as the per-step topics), or (type, QoS).
            msg_type, qos = spec if isinstance(spec, tuple) else (spec, ros.QOS_STEP)
            self.node.create_subscription(msg_type, topic, self._collector(topic), qos)
        self.spin()

    def _collector(self, topic):
        def callback(msg):
            with self.lock:
                self.messages[topic].append(msg)

        return callback

    def since(self, topic: str, start: int = 0) -> list:
        with self.lock:
            return list(self.messages[topic][start:])

    def count(self, topic: str) -> int:
        with self.lock:
            return len(self.messages[topic])


def run_cli(argv, domain_id: int, timeout: float = 60.0) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
    return subprocess.run(
        [str(a) for a in argv], env=env, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL
    )
