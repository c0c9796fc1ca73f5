"""Two network namespaces joined by one veth pair: two "hosts" for the graph, on this machine.

The harness stands in for a vessel network: each side is its own
network namespace with loopback and one end of a veth pair, addressed on a
private /30. Neither end is in the root namespace and no host interface is
touched, so DDS traffic beyond loopback exists only between the two
namespaces. Partitions are the veth link set down for a stated time;
congestion is a ``tbf`` rate limit on the veth (this kernel has no netem).

Everything is named after this process and a random tag (``dp<tag>v`` /
``dp<tag>s``), so concurrent runs never collide, and everything is removed
at the end, even on failure or Ctrl-C: the processes started inside (by
PID), every process still in a namespace (``ip netns pids``), then the
namespaces (which takes their veth ends with them).

DDS inside: Fast DDS is the only RMW here. Each side finds
the other with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (multicast discovery
over the veth, as on a vessel's own network), and no ``ROS_STATIC_PEERS``:
Fast DDS replaces its multicast initial peer with the static peers, so the
nodes of one side would no longer find each other, and it contacts only the
first few participant ids of each static peer (measured: a 7-participant side
with static peers set never matched). The shared-memory transport is switched
off (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``): both namespaces share one
/dev/shm and one host id, and Fast DDS would otherwise carry data between
them through memory, past the link a partition sets down. Two real hosts
share no memory; UDP is what they have.
"""

from __future__ import annotations

import os
import secrets
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass, field

#: The /30 the two veth ends are addressed on (inside the namespaces only).
SUBNET = "10.213.7.{}"
PREFIX = 30


class Unavailable(RuntimeError):
    """Network namespaces cannot be made here; the message says why (the tests skip with it)."""


def _ip(*args: str, check: bool = True, timeout: float = 10.0) -> subprocess.CompletedProcess:
    done = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)
    if check and done.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {done.stderr.strip() or done.returncode}")
    return done


@dataclass
class Side:
    """One namespace: its name, its veth end and that end's address."""

    netns: str
    dev: str
    address: str


@dataclass
class NetnsPair:
    """``vessel`` and ``shore`` (or any two roles): two namespaces, one veth pair between them."""

    a: Side
    b: Side
    popens: list[subprocess.Popen] = field(default_factory=list)

    # ------------------------------------------------------------ building and removing

    @classmethod
    def create(cls) -> NetnsPair:
        """Build both namespaces; raises :class:`Unavailable` (with the reason) where that is not possible."""
        if os.geteuid() != 0:
            raise Unavailable("network namespaces need root (the netns tests run as root on CI)")
        if shutil.which("ip") is None:
            raise Unavailable("no 'ip' command (iproute2) on this machine")
        # The PID alone is not unique across PID namespaces (containers, sandboxes).
        tag = f"{os.getpid() % 100000}{secrets.token_hex(2)}"
        pair = cls(Side(f"dp{tag}v", f"dp{tag}va", SUBNET.format(1)), Side(f"dp{tag}s", f"dp{tag}sa", SUBNET.format(2)))
        made = []
        try:
            for side in (pair.a, pair.b):
                done = _ip("netns", "add", side.netns, check=False)
                if done.returncode != 0:
                    raise Unavailable(f"cannot create a network namespace: ip netns add: {done.stderr.strip()}")
                made.append(side)
            done = _ip(
                "link",
                "add",
                pair.a.dev,
                "netns",
                pair.a.netns,
                "type",
                "veth",
                "peer",
                "name",
                pair.b.dev,
                "netns",
                pair.b.netns,
                check=False,
            )
            if done.returncode != 0:
                raise Unavailable(f"cannot create a veth pair between namespaces: {done.stderr.strip()}")
            for side in (pair.a, pair.b):
                # IPv4 only, as the DDS inside (UDPv4): no IPv6 link-local address, DAD or MLD on the link.
                _sysctl(side.netns, "net.ipv6.conf.all.disable_ipv6=1", "net.ipv6.conf.default.disable_ipv6=1")
                _ip("-n", side.netns, "link", "set", "lo", "up")
                _ip("-n", side.netns, "addr", "add", f"{side.address}/{PREFIX}", "dev", side.dev)
                _ip("-n", side.netns, "link", "set", side.dev, "up")
            pair.wait_carrier()
        except BaseException:
            for side in made:
                _ip("netns", "delete", side.netns, check=False)
            raise
        return pair

    def close(self) -> list[int]:
        """Stop every process (ours by PID, then any left in the namespaces), delete both namespaces.

        Returns the PIDs that had to be killed because they outlived SIGINT and SIGTERM.
        """
        killed = []
        for popen in self.popens:
            if popen.poll() is None:
                _signal(popen.pid, signal.SIGCONT)  # a stopped process would not act on SIGINT
                _signal(popen.pid, signal.SIGINT)
        for popen in self.popens:
            try:
                popen.wait(20)
            except subprocess.TimeoutExpired:
                popen.kill()
                killed.append(popen.pid)
                popen.wait(5)
        for side in (self.a, self.b):
            for pid in self.pids_in(side):
                killed.append(pid)
                _signal(pid, signal.SIGCONT)
                _signal(pid, signal.SIGKILL)
        deadline = time.monotonic() + 10
        while any(self.pids_in(s) for s in (self.a, self.b)) and time.monotonic() < deadline:
            time.sleep(0.05)
        for side in (self.a, self.b):
            _ip("netns", "delete", side.netns, check=False)
        return killed

    def __enter__(self) -> NetnsPair:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @staticmethod
    def pids_in(side: Side) -> list[int]:
        done = _ip("netns", "pids", side.netns, check=False)
        return [int(p) for p in done.stdout.split()] if done.returncode == 0 else []

    # ------------------------------------------------------------ processes

    def peer_of(self, side: Side) -> Side:
        return self.b if side is self.a else self.a

    def env(self, side: Side, domain_id: int, base: dict | None = None) -> dict:
        """The environment of a ROS process in ``side``: our domain, discovery on the subnet, UDP only."""
        env = dict(os.environ if base is None else base)
        env.pop("ROS_STATIC_PEERS", None)
        env.update(
            {
                "ROS_DOMAIN_ID": str(domain_id),
                "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
                "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",
                "PYTHONUNBUFFERED": "1",
            }
        )
        return env

    def start(self, side: Side, argv, domain_id: int, **kwargs) -> subprocess.Popen:
        """Start ``argv`` inside ``side`` (``ip netns exec`` execs it: the PID is the command's own)."""
        kwargs.setdefault("stdout", subprocess.PIPE)
        kwargs.setdefault("stderr", subprocess.PIPE)
        kwargs.setdefault("text", True)
        env = self.env(side, domain_id, kwargs.pop("env", None))
        popen = subprocess.Popen(
            ["ip", "netns", "exec", side.netns, *[str(a) for a in argv]], stdin=subprocess.DEVNULL, env=env, **kwargs
        )
        self.popens.append(popen)
        return popen

    def run(self, side: Side, argv, domain_id: int, timeout: float = 60.0) -> subprocess.CompletedProcess:
        """Run ``argv`` inside ``side`` to completion (a CLI on the shore)."""
        popen = self.start(side, argv, domain_id)
        try:
            out, err = popen.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            popen.kill()
            out, err = popen.communicate()
            raise AssertionError(f"{argv} did not finish within {timeout} s: {err}") from None
        return subprocess.CompletedProcess(popen.args, popen.returncode, out, err)

    # ------------------------------------------------------------ faults

    def link(self, up: bool) -> None:
        """Both veth ends up or down: a partition is ``link(False)`` ... ``link(True)``.

        Up returns once both ends have carrier (see :meth:`wait_carrier`).
        """
        for side in (self.a, self.b):
            _ip("-n", side.netns, "link", "set", side.dev, "up" if up else "down")
        if up:
            self.wait_carrier()

    def has_carrier(self, side: Side) -> bool:
        done = _ip("-n", side.netns, "-o", "link", "show", "dev", side.dev, check=False)
        flags = done.stdout.split("<", 1)[-1].split(">", 1)[0].split(",")
        return "LOWER_UP" in flags and "NO-CARRIER" not in flags and " state UP " in done.stdout

    def wait_carrier(self, timeout: float = 10.0) -> None:
        """Until both veth ends have carrier (the kernel reports it late, up to a second after ``link set up``).

        A Fast DDS participant created before then finds the veth not running and
        announces itself on loopback only: measured, half of the split graphs started
        at once after ``create`` never matched across the link; none did after a wait.
        """
        deadline = time.monotonic() + timeout
        while not all(self.has_carrier(side) for side in (self.a, self.b)):
            if time.monotonic() > deadline:
                raise RuntimeError(
                    f"the veth between {self.a.netns} and {self.b.netns} has no carrier after {timeout} s"
                )
            time.sleep(0.01)  # polling the kernel's link state

    def partition(self, seconds: float) -> tuple[float, float]:
        """Set the link down for ``seconds``, then up; the wall-clock times (``time.time()``) of both.

        ``down`` is taken as soon as the first end is down (a veth whose peer is down has
        no carrier: nothing passes either way from then on), ``up`` once both ends are
        up again and have carrier (the link can carry traffic from then on). Traffic may
        pass a little before ``up``: from :attr:`restoring`, when the ends are set up.
        """
        _ip("-n", self.a.netns, "link", "set", self.a.dev, "down")
        down = time.time()
        try:
            _ip("-n", self.b.netns, "link", "set", self.b.dev, "down")
            time.sleep(
                max(0.0, seconds - (time.time() - down))
            )  # the partition's stated length, not a wait for an event
        finally:
            #: The wall-clock time the last partition began to end: nothing passed before it.
            self.restoring = time.time()
            self.link(True)
        return down, time.time()

    def rate_limit(self, rate: str | None, burst: str = "16kb", latency: str = "50ms") -> None:
        """A ``tbf`` rate limit (e.g. ``"200kbit"``) on both veth ends; ``None`` removes it.

        The bucket must hold more than one full packet: with a burst below the MTU, tbf
        drops every larger packet (DDS discovery's among them) whatever the rate.
        """
        for side in (self.a, self.b):
            if rate is None:
                subprocess.run(
                    ["tc", "-n", side.netns, "qdisc", "del", "dev", side.dev, "root"],
                    capture_output=True,
                    stdin=subprocess.DEVNULL,
                    timeout=10,
                )
                continue
            done = subprocess.run(
                [
                    "tc",
                    "-n",
                    side.netns,
                    "qdisc",
                    "replace",
                    "dev",
                    side.dev,
                    "root",
                    "tbf",
                    "rate",
                    rate,
                    "burst",
                    burst,
                    "latency",
                    latency,
                ],
                capture_output=True,
                text=True,
                stdin=subprocess.DEVNULL,
                timeout=10,
            )
            if done.returncode != 0:
                raise RuntimeError(f"tc tbf on {side.dev}: {done.stderr.strip()}")

    def link_counters(self, side: Side) -> dict[str, int]:
        """Bytes and packets through ``side``'s veth end (``tx_bytes``, ``rx_bytes``, ...)."""
        out = {}
        for name in ("tx_bytes", "rx_bytes", "tx_packets", "rx_packets"):
            done = subprocess.run(
                ["ip", "netns", "exec", side.netns, "cat", f"/sys/class/net/{side.dev}/statistics/{name}"],
                capture_output=True,
                text=True,
                stdin=subprocess.DEVNULL,
                timeout=10,
            )
            out[name] = int(done.stdout.strip() or 0)
        return out


def _sysctl(netns: str, *settings: str) -> None:
    """``sysctl -w`` inside ``netns`` (its own network sysctls: the host's are not touched)."""
    done = subprocess.run(
        ["ip", "netns", "exec", netns, "sysctl", "-qw", *settings],
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
        timeout=10,
    )
    if done.returncode != 0:
        raise RuntimeError(f"sysctl in {netns}: {done.stderr.strip() or done.returncode}")


def _signal(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except ProcessLookupError:
        pass
