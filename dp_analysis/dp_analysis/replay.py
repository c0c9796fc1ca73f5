"""``dp-replay BAG``: a recorded run read back, with no ROS graph.

- ``dp-replay BAG [--json]``: the metrics of ``summary.json`` recomputed from the
  bag alone (``dp_core.metrics.summary`` of :func:`dp_analysis.analysis.load_run`)
  plus the messages per topic; a table, or exactly one JSON object.
- ``dp-replay BAG --plot DIR [--force]``: also the figures of
  :mod:`dp_analysis.plots` (the paper's Figs. 7-14) into DIR.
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
  This one needs rclpy and a ``ROS_DOMAIN_ID``; it lives in
  :mod:`dp_bringup.republish`, whose ``main`` is the ``dp-replay`` command.

Bags recorded under any namespace are read (``dp-run --namespace``).

Exit codes: 0 ok, 2 bad input (not a bag, missing topics, damaged bag,
output directory in the way), 3 republish could not complete (time-out).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path

from dp_analysis.bag import BagError

#: What ``--republish`` calls: ``(bag, rate, wait_subscribers, wait_timeout, namespace) -> exit code``.
Republisher = Callable[[Path, float, int, float, "str | None"], int]

PROG = "dp-replay"


def fail(message: str, code: int = 2) -> int:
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
    from dp_analysis.plots import FIGURES

    if directory.exists() and not directory.is_dir():
        raise BagError(f"--plot {directory} exists and is not a directory")
    if directory.is_dir() and any(directory.iterdir()):
        if not force:
            raise BagError(f"--plot {directory} exists and is not empty; not overwriting it without --force")
        for name in FIGURES:  # our own figures only: stale ones must not survive a redraw
            (directory / f"{name}.png").unlink(missing_ok=True)


def analyse(bag: Path, plot_dir: Path | None, as_json: bool, force: bool) -> int:
    from dp_analysis.analysis import missing_message, open_bag

    try:
        if plot_dir is not None:
            _prepare_plot_dir(plot_dir, force)
        recording = open_bag(bag)
    except BagError as exc:
        return fail(str(exc))
    code = 0
    if plot_dir is not None:
        from dp_analysis.analysis import configuration_matrix
        from dp_analysis.plots import plot_run

        B = configuration_matrix(recording.info, recording.run.names)
        written, skipped = plot_run(recording.run, plot_dir, recording.events, recording.missing, B=B)
        for path in written.values():
            print(f"{PROG}: wrote {path}", file=sys.stderr)
        for name, lacking in skipped.items():
            print(f"{PROG}: figure '{name}' not drawn: missing {', '.join(lacking)}", file=sys.stderr)
    if recording.missing:
        # The metrics need every analysis topic; the figures that could be drawn are.
        code = fail(missing_message(bag, recording.missing))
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
    from dp_analysis.bag import repair

    try:
        report = repair(bag)
    except BagError as exc:
        return fail(str(exc))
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


def list_diagnostics(bag: Path, as_json: bool) -> int:
    from dp_analysis.analysis import diagnostic_events

    try:
        events = diagnostic_events(bag)
    except BagError as exc:
        return fail(str(exc))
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
    from dp_analysis.analysis import open_bag
    from dp_analysis.animate import animate

    if target.exists() and not force:
        return fail(f"--animate {target} exists; not overwriting it without --force")
    if not target.parent.is_dir():
        return fail(f"--animate {target}: directory {target.parent} does not exist")
    try:
        result = animate(open_bag(bag), target, fps=fps, speed=speed)
    except BagError as exc:
        return fail(str(exc))
    if as_json:
        print(json.dumps(result))
    else:
        print(
            f"{PROG}: wrote {target}: {result['frames']} frames of {result['width']} x {result['height']} px "
            f"at {fps:g} fps ({result['speed']:g} s of run per second)"
        )
    return 0


def main(argv: list[str] | None = None, republisher: Republisher | None = None) -> int:
    """dp-replay's command line; ``republisher`` is what ``--republish`` calls (:mod:`dp_bringup.republish` gives it)."""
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
        return fail(f"--fps must lie in (0, 60], got {args.fps}")
    if args.speed is not None and not (math.isfinite(args.speed) and args.speed > 0):
        return fail(f"--speed must be a positive number, got {args.speed}")
    namespace = None
    if args.namespace is not None:
        from dp_graph.names import namespace_of

        try:
            namespace = namespace_of(args.namespace)
        except ValueError as exc:
            return fail(f"--namespace: {exc}")
    if args.rate < 0 or not math.isfinite(args.rate):
        return fail(f"--rate must be finite and >= 0, got {args.rate}")
    if args.wait_subscribers < 0:
        return fail(f"--wait-subscribers must be >= 0, got {args.wait_subscribers}")
    if args.repair:
        if args.republish or args.plot:
            return fail("--repair goes alone; run the analysis afterwards")
        return do_repair(args.bag, args.json)
    if args.republish:
        if republisher is None:
            return fail("--republish needs ROS: run the dp-replay command (dp_bringup.republish), not this module")
        return republisher(args.bag, args.rate, args.wait_subscribers, args.wait_timeout, namespace)
    if args.diagnostics:
        return list_diagnostics(args.bag, args.json)
    if args.animate is not None:
        return do_animate(args.bag, args.animate, args.fps, args.speed, args.force, args.json)
    return analyse(args.bag, args.plot, args.json, args.force)


if __name__ == "__main__":
    sys.exit(main())
