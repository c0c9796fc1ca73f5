"""``dp-replay``, the command: :mod:`dp_analysis.replay` with ``--republish``, the one part that needs ROS.

``dp-replay BAG --republish [--rate X] [--wait-subscribers N] [--namespace NS]``
publishes the recorded messages (raw CDR bytes) back onto their topics in
recorded order at X times the recorded pace (0: as fast as possible),
``/clock`` included, under namespace NS (default: the names as recorded).
Every other form of ``dp-replay`` is offline and goes to
:func:`dp_analysis.replay.main` unchanged.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from dp_analysis.bag import BagError
from dp_analysis.replay import PROG, fail
from dp_analysis.replay import main as replay_main
from dp_graph.domain import discovery_defaults


def _subscribers_ready(node, publishers: dict, wanted: int) -> bool:
    """At least ``wanted`` subscriber nodes, and every subscription they hold on our topics matched."""
    nodes = set()
    for topic, pub in publishers.items():
        infos = [i for i in node.get_subscriptions_info_by_topic(topic)]
        for info in infos:
            nodes.add((info.node_namespace, info.node_name))
        if pub.get_subscription_count() < len(infos):
            return False
    return len(nodes) >= wanted


def _target_topic(recorded: str, bag_ns: str, namespace: str | None) -> str:
    """A recorded name under ``namespace`` (None: as recorded); ``/clock`` stays global."""
    from dp_graph import names

    if namespace is None:
        return recorded
    name = names.canonical(recorded, bag_ns)
    return name if name == names.CLOCK else names.resolve(name.lstrip("/"), namespace)


def republish(bag: Path, rate: float, wait_subscribers: int, wait_timeout: float, namespace: str | None = None) -> int:
    from dp_analysis.analysis import bag_namespace, message_counts

    try:
        counts = message_counts(bag)
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except BagError as exc:
        return fail(str(exc))
    discovery_defaults(os.environ)
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile

    from dp_bringup.recorder import message_class
    from dp_graph.contract import QOS_STEP

    rclpy.init(args=[PROG])
    node = rclpy.create_node("dp_replay")
    published = 0
    try:
        try:
            with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.EMPTY)) as reader:
                publishers = {}
                bag_ns = bag_namespace(bag, [c.topic for c in reader.connections])
                for c in reader.connections:
                    if c.topic in publishers:
                        continue
                    # QOS_STEP's policies, as deep as the topic so that even --rate 0 drops nothing.
                    qos = QoSProfile(
                        history=QOS_STEP.history,
                        depth=max(QOS_STEP.depth, counts.get(c.topic, 0)),
                        reliability=QOS_STEP.reliability,
                        durability=QOS_STEP.durability,
                    )
                    publishers[c.topic] = node.create_publisher(
                        message_class(c.msgtype), _target_topic(c.topic, bag_ns, namespace), qos
                    )
                if wait_subscribers > 0:
                    deadline = time.monotonic() + wait_timeout
                    while not _subscribers_ready(node, publishers, wait_subscribers):
                        if time.monotonic() > deadline:
                            return fail(
                                f"timed out after {wait_timeout:g} s waiting for {wait_subscribers} subscriber node(s)",
                                3,
                            )
                        rclpy.spin_once(node, timeout_sec=0.05)
                print(
                    f"{PROG}: republishing {sum(counts.values())} messages on {len(publishers)} topics from {bag}"
                    f" at {'full speed' if rate == 0 else f'x{rate:g}'}",
                    file=sys.stderr,
                )
                start = time.monotonic()
                first = None
                for connection, log_time, raw in reader.messages():
                    if rate > 0:
                        first = log_time if first is None else first
                        delay = start + (log_time - first) * 1e-9 / rate - time.monotonic()
                        if delay > 0:
                            time.sleep(delay)
                    publishers[connection.topic].publish(bytes(raw))
                    published += 1
                wall = time.monotonic() - start
        except BagError as exc:
            return fail(str(exc))
        except Exception as exc:  # noqa: BLE001 - a damaged file raises several types
            if published == 0 and not isinstance(exc, (ImportError, AttributeError)):
                return fail(
                    f"{bag}: cannot read the bag ({exc}); if the recorder was killed, run {PROG} --repair {bag}"
                )
            raise
        # Reliable delivery: every matched subscriber acknowledges before we leave.
        for topic, pub in publishers.items():
            if not pub.wait_for_all_acked(Duration(seconds=wait_timeout)):
                return fail(f"timed out waiting for the subscribers of {topic} to acknowledge", 3)
        print(f"{PROG}: republished {published} messages in {wall:.2f} s", file=sys.stderr)
        return 0
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


def main(argv: list[str] | None = None) -> int:
    return replay_main(argv, republisher=republish)


if __name__ == "__main__":
    sys.exit(main())
