"""One publish→callback hop between two processes, measured by ping-pong.

``python bench/pingpong.py echo`` runs the echo side; ``python bench/pingpong.py
ping --count N --out FILE`` the pinging side, which writes the one-way hop
latencies (µs) as JSON. Both sides use the graph's per-step QoS
(``dp_graph.contract.QOS_STEP``: reliable, transient-local, depth 100), a real
per-step message type (``geometry_msgs/WrenchStamped``) and the executor named
by ``DP_EXECUTOR`` (``single``: SingleThreadedExecutor, ``events``:
EventsExecutor), both driven by ``spin_once(timeout_sec=0.1)`` in a loop.

Each ping carries ``time.monotonic_ns()`` taken just before ``publish()``
(CLOCK_MONOTONIC is one clock for every process of the machine); the echo's
callback takes the time on entry, so one sample is exactly one graph hop:
serialise, DDS over loopback, wake-up of the other process's executor, take,
deserialise and dispatch to the Python callback. The echo publishes the pong
the same way, so each round trip gives two one-way samples. Pings go one at a
time (the next one leaves from the pong's callback), as steps do in lock-step.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.node import Node  # noqa: E402

from dp_graph import ros  # noqa: E402

PING = "/bench/ping"
PONG = "/bench/pong"
DONE = -1  # force.y of a ping asking the echo to exit


def _stamp(msg: WrenchStamped, ns: int) -> None:
    msg.header.stamp.sec = ns // 1_000_000_000
    msg.header.stamp.nanosec = ns % 1_000_000_000


def _ns(msg: WrenchStamped) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class Echo(Node):
    def __init__(self):
        super().__init__("bench_echo")
        self.pub = self.create_publisher(WrenchStamped, PONG, ros.QOS_STEP)
        self.create_subscription(WrenchStamped, PING, self.on_ping, ros.QOS_STEP)
        self.done = False

    def on_ping(self, msg: WrenchStamped) -> None:
        t = time.monotonic_ns()
        if msg.wrench.force.y == DONE:
            self.done = True
            return
        out = WrenchStamped()
        out.wrench.force.x = float(t - _ns(msg))  # the ping's one-way latency, ns
        out.wrench.force.z = msg.wrench.force.z  # sequence number
        _stamp(out, time.monotonic_ns())
        self.pub.publish(out)


class Pinger(Node):
    def __init__(self, count: int, warmup: int):
        super().__init__("bench_pinger")
        self.count = count
        self.warmup = warmup
        self.pub = self.create_publisher(WrenchStamped, PING, ros.QOS_STEP)
        self.create_subscription(WrenchStamped, PONG, self.on_pong, ros.QOS_STEP)
        self.seq = 0
        self.samples: list[float] = []
        self.finished = False

    def ping(self) -> None:
        msg = WrenchStamped()
        msg.wrench.force.z = float(self.seq)
        _stamp(msg, time.monotonic_ns())
        self.pub.publish(msg)

    def on_pong(self, msg: WrenchStamped) -> None:
        t = time.monotonic_ns()
        if int(msg.wrench.force.z) != self.seq:
            return  # a transient-local replay of an old pong
        if self.seq >= self.warmup:
            self.samples.append(msg.wrench.force.x / 1e3)
            self.samples.append((t - _ns(msg)) / 1e3)
        self.seq += 1
        if self.seq >= self.warmup + self.count:
            self.finished = True
            return
        self.ping()


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("role", choices=["echo", "ping"])
    p.add_argument("--count", type=int, default=2000, help="round trips timed (two samples each)")
    p.add_argument("--warmup", type=int, default=200)
    p.add_argument("--timeout", type=float, default=60.0)
    p.add_argument("--out", type=Path)
    args = p.parse_args(argv)
    rclpy.init()
    if os.environ.get("DP_EXECUTOR", "single") == "events":
        from rclpy.experimental import EventsExecutor

        executor = EventsExecutor()
    else:
        executor = rclpy.executors.SingleThreadedExecutor()
    try:
        if args.role == "echo":
            node = Echo()
            executor.add_node(node)
            deadline = time.monotonic() + args.timeout
            while not node.done and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
            return 0
        node = Pinger(args.count, args.warmup)
        executor.add_node(node)
        deadline = time.monotonic() + args.timeout
        while node.pub.get_subscription_count() < 1 or node.count_publishers(PONG) < 1:
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                print("pingpong: the echo never matched", file=sys.stderr)
                return 4
        time.sleep(0.5)  # let both directions finish matching
        start = time.monotonic()
        node.ping()
        while not node.finished:
            executor.spin_once(timeout_sec=0.1)
            if time.monotonic() > deadline:
                print(f"pingpong: timed out after {node.seq} round trips", file=sys.stderr)
                return 4
        wall = time.monotonic() - start
        stop = WrenchStamped()
        stop.wrench.force.y = float(DONE)
        node.pub.publish(stop)
        time.sleep(0.2)
        if args.out:
            args.out.write_text(json.dumps({"samples_us": node.samples, "round_trips": node.seq, "wall_s": wall}))
        return 0
    finally:
        executor.shutdown()
        rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
