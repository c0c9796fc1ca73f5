"""What a run leaves besides its bag: ``summary.json`` (and the text summary), or ``host.json`` (``--nodes``).

``summary.json`` holds the metrics of the recorded run (``dp_core.metrics``),
the run's timing and identity, the messages per topic in the bag, the
restarts (``--respawn``) and the fault detector's fate. A run that ended on a
limit (exit 7, or 4 once the timeline had begun) also has ``incomplete``:
why, and per topic short of a complete run the messages expected and recorded.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from dp_bringup.waits import EXIT_BAD_BAG, EXIT_DETECTOR_DIED, EXIT_OK, RecordingIncomplete, RunError
from dp_core.metrics import summary as metric_summary


def ensure_readable(bag: Path) -> str | None:
    """Rebuild the bag's index and metadata if its recorder was killed before it closed it; what was done, or None."""
    from dp_analysis.bag import BagError, mcap_files, repair

    if not bag.is_dir() or (bag / "metadata.yaml").is_file() or not mcap_files(bag):
        return None
    try:
        report = repair(bag)
    except (BagError, OSError, ValueError) as exc:
        return f"the recorder left {bag} unclosed and it could not be repaired: {exc}"
    return f"the recorder left {bag} unclosed; rebuilt its index from {report.messages} messages"


def incomplete(error: RunError, expected: dict[str, int], counts: dict[str, int]) -> dict:
    """summary.json's ``incomplete``: why the run ended early, and each topic short of ``expected`` in the bag."""
    section = {
        "reason": str(error).splitlines()[0],
        "exit_code": error.exit_code,
        "waited_s": round(error.waited_s, 3) if isinstance(error, RecordingIncomplete) else None,
        "topics": {
            topic: {"expected": n, "recorded": counts.get(topic, 0)}
            for topic, n in sorted(expected.items())
            if counts.get(topic, 0) < n
        },
    }
    if isinstance(error, RecordingIncomplete):
        # What the recorder said it held when the wait ran out (the bag may hold more: it drains on close).
        section["recorder_reported"] = {t: error.reported.get(t, 0) for t in sorted(error.expected)}
    return section


def write_summary(
    out: Path,
    bag: Path,
    wall: float,
    fields: dict,
    restarts: list[dict] | None,
    detector_death: str | None,
    fault_detection: bool,
    error: RunError | None = None,
    expected: dict[str, int] | None = None,
) -> int:
    """``OUT/summary.json`` and the text summary from the bag; the run's exit code.

    ``fields``: what the bag cannot say (mode, domain, namespace). ``error``:
    the limit the run ended on (then ``incomplete`` is written, against ``expected``).
    """
    from dp_analysis.analysis import load_run_and_counts

    try:
        run, counts = load_run_and_counts(bag, allow_missing=error is not None)
        result = metric_summary(run)
    except ValueError as exc:
        if error is None:
            print(f"dp-run: the run finished but its bag cannot be analysed: {exc}", file=sys.stderr)
            return EXIT_BAD_BAG
        result, counts = {}, _counts_or_empty(bag)
    except (IndexError, ZeroDivisionError):
        if error is None:
            raise
        result, counts = {}, _counts_or_empty(bag)  # a run cut short before its first step has no metrics
    result["wall_time"] = wall
    if "sim_time" in result:
        result["real_time_factor"] = result["sim_time"] / wall if wall > 0 else math.inf
    result.update(fields)
    result["bag"] = str(bag)
    result["messages"] = dict(sorted(counts.items()))
    if restarts is not None:
        result["restarts"] = restarts
    if fault_detection:
        result["fault_detector"] = {"alive": detector_death is None, "report": detector_death or ""}
    if error is not None:
        result["incomplete"] = incomplete(error, expected or {}, counts)
    (out / "summary.json").write_text(json.dumps(result, indent=2) + "\n")
    if error is not None:
        short = ", ".join(f"{t} {c['recorded']} of {c['expected']}" for t, c in result["incomplete"]["topics"].items())
        print(
            f"dp-run: the run is incomplete (exit {error.exit_code}): {result['incomplete']['reason']}; "
            f"the bag holds {short or 'every message expected'}; wrote {out / 'summary.json'} and the bag {bag}",
            file=sys.stderr,
        )
        return error.exit_code
    from dp_core.cli import format_summary

    print(format_summary(result))
    print(f"dp-run: wrote {out / 'summary.json'} and the bag {bag}")
    if detector_death is not None:
        print(
            f"dp-run: the run completed without fault detection from some step on: {detector_death.splitlines()[0]}",
            file=sys.stderr,
        )
        return EXIT_DETECTOR_DIED
    return EXIT_OK


def _counts_or_empty(bag: Path) -> dict[str, int]:
    from dp_analysis.analysis import read_messages

    try:
        return read_messages(bag, topics=set())[1]
    except ValueError:
        return {}


def write_host(out: Path, info: dict) -> None:
    """``--nodes``: OUT/host.json, what this host ran and how its part ended."""
    (out / "host.json").write_text(json.dumps(info, indent=2) + "\n")
