"""``dp-replay BAG``: a recorded run read back, with no ROS graph.

- ``dp-replay BAG [--json]``: the metrics of ``summary.json`` recomputed from the
  bag alone (``dp_core.metrics.summary`` of :func:`dp_sim.analysis.load_run`)
  plus the messages per topic; a table, or exactly one JSON object.
- ``dp-replay BAG --plot DIR [--force]``: also the figures of
  :mod:`dp_sim.plots` (the paper's Figs. 7-14) into DIR.
- ``dp-replay --repair BAG``: rebuild ``metadata.yaml`` and the MCAP summary
  and index of a bag whose recorder was killed, and say what was recovered.
- ``dp-replay BAG --diagnostics [--json]``: the non-OK diagnostics of the
  bag (each status's change to WARN/ERROR and back to OK) with their times.
- ``dp-replay BAG --animate FILE.gif [--fps F] [--speed S]``: a top-down
  animation of the run from the bag alone (``.mp4`` where ffmpeg exists).
- ``dp-replay BAG --republish [--rate X] [--wait-subscribers N] [--namespace NS]``:
  publish the recorded messages (raw CDR bytes) back onto their topics in
  recorded order at X times the recorded pace (0: as fast as possible),
  ``/clock`` included, under namespace NS (default: the names as recorded).
  This one needs rclpy and a ``ROS_DOMAIN_ID``.

Bags recorded under any namespace are read (``dp-run --namespace``).

Exit codes: 0 ok, 2 bad input (not a bag, missing topics, damaged bag,
output directory in the way), 3 republish could not complete (time-out).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

from dp_sim.bag import BagError

PROG = "dp-replay"


def _fail(message: str, code: int = 2) -> int:
    print(f"{PROG}: {message}", file=sys.stderr)
    return code


def metrics_of(recording) -> dict:
    """The metric fields of summary.json recomputed from a bag, with its message counts."""
    from dp_core.metrics import summary

    result = summary(recording.run)
    result["mode"] = recording.info.get("mode", "unknown")
    result["bag"] = str(recording.bag)
    result["messages"] = dict(sorted(recording.counts.items()))
    return result


def format_metrics(result: dict) -> str:
    from dp_core.cli import format_summary

    lines = [format_summary(result), "  messages per topic:"]
    width = max((len(t) for t in result["messages"]), default=0)
    lines += [f"    {topic:<{width}}  {count:>8}" for topic, count in result["messages"].items()]
    return "\n".join(lines)


def _prepare_plot_dir(directory: Path, force: bool) -> None:
    from dp_sim.plots import FIGURES

    if directory.exists() and not directory.is_dir():
        raise BagError(f"--plot {directory} exists and is not a directory")
    if directory.is_dir() and any(directory.iterdir()):
        if not force:
            raise BagError(f"--plot {directory} exists and is not empty; not overwriting it without --force")
        for name in FIGURES:  # our own figures only: stale ones must not survive a redraw
            (directory / f"{name}.png").unlink(missing_ok=True)


def analyse(bag: Path, plot_dir: Path | None, as_json: bool, force: bool) -> int:
    from dp_sim.analysis import missing_message, open_bag

    try:
        if plot_dir is not None:
            _prepare_plot_dir(plot_dir, force)
        recording = open_bag(bag)
    except BagError as exc:
        return _fail(str(exc))
    code = 0
    if plot_dir is not None:
        from dp_sim.analysis import configuration_matrix
        from dp_sim.plots import plot_run

        B = configuration_matrix(recording.info, recording.run.names)
        written, skipped = plot_run(recording.run, plot_dir, recording.events, recording.missing, B=B)
        for name, path in written.items():
            print(f"{PROG}: wrote {path}", file=sys.stderr)
        for name, lacking in skipped.items():
            print(f"{PROG}: figure '{name}' not drawn: missing {', '.join(lacking)}", file=sys.stderr)
    if recording.missing:
        # The metrics need every analysis topic; the figures that could be drawn are.
        code = _fail(missing_message(bag, recording.missing))
        if as_json:
            print(
                json.dumps(
                    {
                        "bag": str(bag),
                        "error": "missing topics",
                        "missing_topics": list(recording.missing),
                        "messages": dict(sorted(recording.counts.items())),
                    }
                )
            )
        return code
    result = metrics_of(recording)
    print(json.dumps(result) if as_json else format_metrics(result))
    return code


def do_repair(bag: Path, as_json: bool) -> int:
    from dp_sim.bag import repair

    try:
        report = repair(bag)
    except BagError as exc:
        return _fail(str(exc))
    if as_json:
        print(
            json.dumps(
                {
                    "bag": str(bag),
                    "recovered": report.messages,
                    "per_topic": report.per_topic,
                    "truncated_bytes": report.truncated_bytes,
                }
            )
        )
        return 0
    print(
        f"{PROG}: repaired {bag}: recovered {report.messages} messages"
        f" ({report.truncated_bytes} trailing bytes of an incomplete chunk dropped)"
    )
    width = max((len(t) for t in report.per_topic), default=0)
    for topic, count in sorted(report.per_topic.items()):
        print(f"  {topic:<{width}}  {count:>8}")
    return 0


# ---------------------------------------------------------------- republish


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


def list_diagnostics(bag: Path, as_json: bool) -> int:
    from dp_sim.analysis import diagnostic_events

    try:
        events = diagnostic_events(bag)
    except BagError as exc:
        return _fail(str(exc))
    if as_json:
        print(json.dumps({"bag": str(bag), "diagnostics": [e.__dict__ for e in events]}))
        return 0
    if not events:
        print(f"{PROG}: {bag}: every diagnostic status stayed OK")
        return 0
    width = max(len(e.name) for e in events)
    print(f"non-OK diagnostics of {bag} (t in s of the run):")
    for e in events:
        print(f"  t = {e.t:8.2f}  {e.level:<5}  {e.name:<{width}}  {e.message}")
    return 0


def do_animate(bag: Path, target: Path, fps: float, speed: float | None, force: bool, as_json: bool) -> int:
    from dp_sim.analysis import open_bag
    from dp_sim.animate import animate

    if target.exists() and not force:
        return _fail(f"--animate {target} exists; not overwriting it without --force")
    if not target.parent.is_dir():
        return _fail(f"--animate {target}: directory {target.parent} does not exist")
    try:
        result = animate(open_bag(bag), target, fps=fps, speed=speed)
    except BagError as exc:
        return _fail(str(exc))
    if as_json:
        print(json.dumps(result))
    else:
        print(
            f"{PROG}: wrote {target}: {result['frames']} frames of {result['width']} x {result['height']} px "
            f"at {fps:g} fps ({result['speed']:g} s of run per second)"
        )
    return 0


def _target_topic(recorded: str, bag_ns: str, namespace: str | None) -> str:
    """A recorded name under ``namespace`` (None: as recorded); ``/clock`` stays global."""
    from dp_graph import contract

    if namespace is None:
        return recorded
    name = contract.canonical(recorded, bag_ns)
    return name if name == contract.CLOCK else contract.resolve(name.lstrip("/"), namespace)


def republish(bag: Path, rate: float, wait_subscribers: int, wait_timeout: float, namespace: str | None = None) -> int:
    from dp_sim.analysis import bag_namespace, message_counts

    try:
        counts = message_counts(bag)
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except BagError as exc:
        return _fail(str(exc))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile

    from dp_graph.contract import QOS_STEP
    from dp_sim.recorder import message_class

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
                            return _fail(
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
            return _fail(str(exc))
        except Exception as exc:  # noqa: BLE001 - a damaged file raises several types
            if published == 0 and not isinstance(exc, (ImportError, AttributeError)):
                return _fail(
                    f"{bag}: cannot read the bag ({exc}); if the recorder was killed, run {PROG} --repair {bag}"
                )
            raise
        # Reliable delivery: every matched subscriber acknowledges before we leave.
        for topic, pub in publishers.items():
            if not pub.wait_for_all_acked(Duration(seconds=wait_timeout)):
                return _fail(f"timed out waiting for the subscribers of {topic} to acknowledge", 3)
        print(f"{PROG}: republished {published} messages in {wall:.2f} s", file=sys.stderr)
        return 0
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog=PROG, description="Read back a recorded run: metrics, figures, repair, republish."
    )
    parser.add_argument("bag", type=Path, help="rosbag2 bag directory (metadata.yaml and *.mcap)")
    parser.add_argument("--json", action="store_true", help="print exactly one JSON object")
    parser.add_argument("--plot", type=Path, metavar="DIR", help="write the PNG figures into DIR")
    parser.add_argument("--force", action="store_true", help="write into a non-empty --plot directory")
    parser.add_argument("--repair", action="store_true", help="rebuild metadata.yaml and the MCAP index and summary")
    parser.add_argument(
        "--republish", action="store_true", help="publish the recorded messages onto their topics (needs ROS)"
    )
    parser.add_argument(
        "--rate", type=float, default=1.0, help="--republish pace, x recorded (0: as fast as possible; default 1)"
    )
    parser.add_argument(
        "--wait-subscribers",
        type=int,
        default=0,
        metavar="N",
        help="--republish: first wait for N subscriber nodes with every subscription matched",
    )
    parser.add_argument(
        "--wait-timeout", type=float, default=30.0, help="seconds to wait for subscribers or acknowledgements"
    )
    parser.add_argument(
        "--namespace",
        metavar="NS",
        help="--republish under namespace NS ('' or '/': none) instead of the bag's own names",
    )
    parser.add_argument(
        "--diagnostics", action="store_true", help="list the non-OK diagnostics of the bag with their times"
    )
    parser.add_argument(
        "--animate", type=Path, metavar="FILE", help="write a top-down animation (.gif; .mp4 where ffmpeg exists)"
    )
    parser.add_argument("--fps", type=float, default=10.0, help="--animate frames per second (default 10)")
    parser.add_argument(
        "--speed", type=float, help="--animate seconds of run per second of video (default: duration / 20, at least 1)"
    )
    args = parser.parse_args(argv)
    if not (math.isfinite(args.fps) and 0 < args.fps <= 60):
        return _fail(f"--fps must lie in (0, 60], got {args.fps}")
    if args.speed is not None and not (math.isfinite(args.speed) and args.speed > 0):
        return _fail(f"--speed must be a positive number, got {args.speed}")
    namespace = None
    if args.namespace is not None:
        from dp_graph.contract import namespace_of

        try:
            namespace = namespace_of(args.namespace)
        except ValueError as exc:
            return _fail(f"--namespace: {exc}")
    if args.rate < 0 or not math.isfinite(args.rate):
        return _fail(f"--rate must be finite and >= 0, got {args.rate}")
    if args.wait_subscribers < 0:
        return _fail(f"--wait-subscribers must be >= 0, got {args.wait_subscribers}")
    if args.repair:
        if args.republish or args.plot:
            return _fail("--repair goes alone; run the analysis afterwards")
        return do_repair(args.bag, args.json)
    if args.republish:
        return republish(args.bag, args.rate, args.wait_subscribers, args.wait_timeout, namespace)
    if args.diagnostics:
        return list_diagnostics(args.bag, args.json)
    if args.animate is not None:
        return do_animate(args.bag, args.animate, args.fps, args.speed, args.force, args.json)
    return analyse(args.bag, args.plot, args.json, args.force)


if __name__ == "__main__":
    sys.exit(main())
