"""Two facts about rclpy's executors that decide which one the graph can use.

``python bench/executor_probe.py idle LOOP SECONDS``: the CPU share (of one
core) that one idle node takes under LOOP (``single``: ``SingleThreadedExecutor.spin()``;
``events``: ``EventsExecutor.spin()``; ``events_once``: ``EventsExecutor.spin_once(0.5)``
in a loop). Prints a JSON object.

``python bench/executor_probe.py deliver-sub LOOP SECONDS`` / ``deliver-pub N``: how
many of N messages (std_msgs/Int32 on the graph's per-step QoS, 10 ms apart)
a subscriber spun by LOOP receives. Prints a JSON object.

``python bench/executor_probe.py async-server LOOP`` / ``async-client``: an
``async def`` service callback that awaits a future, completed by a topic
message, as ``/dp/sim/run_until`` in ``vehicle_sim`` and
``/dp/fault_manager/set_thruster_fault`` do. The client prints whether the
reply came.
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy  # noqa: E402
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.task import Future  # noqa: E402
from std_msgs.msg import Empty  # noqa: E402

from dp_interfaces.srv import RunUntil  # noqa: E402


def make_executor(loop: str):
    if loop == "single":
        return rclpy.executors.SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


def _spin(executor, loop: str) -> None:
    """Spin until the report thread ends the process; events_once is spin_once in a loop."""
    if loop == "events_once":
        while True:
            executor.spin_once(timeout_sec=0.5)
    executor.spin()


def idle(loop: str, seconds: float) -> int:
    rclpy.init()
    node = Node("bench_idle_probe")
    executor = make_executor(loop)
    executor.add_node(node)
    t0, w0 = time.process_time(), time.monotonic()

    def report():
        time.sleep(seconds)
        frac = (time.process_time() - t0) / (time.monotonic() - w0)
        print(json.dumps({"loop": loop, "idle_cpu_frac": frac}), flush=True)
        os._exit(0)

    threading.Thread(target=report, daemon=True).start()
    _spin(executor, loop)
    return 0


def deliver_sub(loop: str, seconds: float) -> int:
    from std_msgs.msg import Int32

    from dp_graph import ros

    rclpy.init()
    node = Node("bench_deliver_sub")
    got = []
    node.create_subscription(Int32, "/bench/probe/deliver", lambda m: got.append(m.data), ros.QOS_STEP)
    executor = make_executor(loop)
    executor.add_node(node)

    def report():
        time.sleep(seconds)
        print(json.dumps({"loop": loop, "received": len(got)}), flush=True)
        os._exit(0)

    threading.Thread(target=report, daemon=True).start()
    _spin(executor, loop)
    return 0


def deliver_pub(n: int, seconds: float) -> int:
    from std_msgs.msg import Int32

    from dp_graph import ros

    rclpy.init()
    node = Node("bench_deliver_pub")
    pub = node.create_publisher(Int32, "/bench/probe/deliver", ros.QOS_STEP)
    deadline = time.monotonic() + seconds
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(0.3)
    for i in range(n):
        pub.publish(Int32(data=i))
        time.sleep(0.01)
    print(json.dumps({"published": n, "matched": pub.get_subscription_count()}), flush=True)
    time.sleep(0.5)
    return 0


def async_server(loop: str, seconds: float) -> int:
    rclpy.init()
    node = Node("bench_async_server")
    pending: list[Future] = []

    async def on_request(request, response):
        future = Future()
        pending.append(future)
        await future
        response.success = True
        response.current_step = request.step
        return response

    def kick(_msg):
        for f in pending:
            f.set_result(True)
        pending.clear()

    node.create_service(RunUntil, "/bench/probe/run_until", on_request, callback_group=MutuallyExclusiveCallbackGroup())
    node.create_subscription(Empty, "/bench/probe/kick", kick, 10)
    executor = make_executor(loop)
    executor.add_node(node)
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
    except Exception as exc:  # noqa: BLE001 - the probe reports what the executor raised
        print(json.dumps({"server_error": f"{type(exc).__name__}: {exc}"}), flush=True)
        return 1
    return 0


def async_client(seconds: float) -> int:
    rclpy.init()
    node = Node("bench_async_client")
    client = node.create_client(RunUntil, "/bench/probe/run_until")
    pub = node.create_publisher(Empty, "/bench/probe/kick", 10)
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    ok = client.wait_for_service(timeout_sec=seconds)
    deadline = time.monotonic() + seconds
    while ok and pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    future = client.call_async(RunUntil.Request(step=5))
    executor.spin_until_future_complete(future, timeout_sec=0.3)
    early = future.done()
    pub.publish(Empty())
    executor.spin_until_future_complete(future, timeout_sec=2.0)
    reply = future.result() if future.done() else None
    print(
        json.dumps(
            {
                "service_found": ok,
                "replied_before_kick": early,
                "replied": reply is not None and bool(reply.success) and reply.current_step == 5,
            }
        ),
        flush=True,
    )
    return 0


if __name__ == "__main__":
    role = sys.argv[1]
    if role == "idle":
        sys.exit(idle(sys.argv[2], float(sys.argv[3])))
    if role == "deliver-sub":
        sys.exit(deliver_sub(sys.argv[2], float(sys.argv[3])))
    if role == "deliver-pub":
        sys.exit(deliver_pub(int(sys.argv[2]), float(sys.argv[3])))
    if role == "async-server":
        sys.exit(async_server(sys.argv[2], float(sys.argv[3])))
    if role == "async-client":
        sys.exit(async_client(float(sys.argv[2])))
    raise SystemExit(f"unknown role {role!r}")
