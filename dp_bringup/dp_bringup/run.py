"""``dp-run SCENARIO.yaml [--out DIR] [--realtime] [--namespace NS] [--nodes A,B,.. [--no-timeline]]``.

A scenario through the node graph, recorded.

Every node runs as its own OS process on a fresh ``ROS_DOMAIN_ID`` (unless
one is given) with loopback-only discovery, in namespace ``NS`` if given
(every name but ``/clock`` is relative). The runner waits until every node,
topic and service is matched, plays the scenario's timeline, stops every
process, and writes ``DIR/summary.json`` from the recorded bag.

Lock-step (default): the simulator's clock is held at each event's step
(``dp/sim/run_until``) while the event is applied, so set-points and faults
act at exactly the step the reference simulation applies them. Real time:
the simulator steps on the wall clock from the moment the runner asks it to
run to the final step, and stops there (exactly ``duration * control_rate``
steps).

Across hosts (real time only): ``--nodes`` starts only the named nodes here;
the rest run under a ``dp-run`` on another host of the same domain. Exactly one
of them plays the timeline (set-points, faults, the simulator's start): the
one without ``--no-timeline``. It waits until the whole graph, wherever its
nodes run, is matched, as a single-host run does. A ``--no-timeline`` host
waits for its own nodes, follows the run on ``dp/sim/odom`` and ends after the
final step (or on SIGINT/SIGTERM); see :meth:`dp_bringup.timeline.Timeline.follow`.

Every wait has a limit: ``--timeout`` for a graph event, ``--record-timeout``
for the recorder (lock-step: before each chunk of steps and each event; any
run: at its end). SIGINT or SIGTERM ends a run within seconds, whatever the
graph or the link does (``dp_bringup.signals``).

Exit codes: 0 the run completed; 2 bad arguments or scenario; 3 a node died;
4 a graph event did not come within ``--timeout``; 5 the bag cannot be
analysed; 6 the run completed but the fault detector died during it; 7 the
recorder did not hold every message within ``--record-timeout``: the run
ended there, its bag is closed but short, and ``summary.json`` says which
topics (``incomplete``: expected and recorded per topic); 130 interrupted.

This module is the CLI: it checks the arguments and hands the run to
:class:`dp_bringup.runner.Runner`, which ties the run's jobs together.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
from pathlib import Path

from dp_graph.domain import discovery_defaults

discovery_defaults(os.environ)

from dp_bringup.graph_spec import (  # noqa: E402
    DEFAULT_VIZ_RATE,
    DETECTOR,
    NODE_NAMES,
    VISUALIZER,
    load_node_parameters,
    parse_nodes,
)
from dp_bringup.runner import Runner  # noqa: E402
from dp_bringup.supervisor import MAX_RESPAWNS, RESPAWNED  # noqa: E402
from dp_bringup.waits import EXIT_USAGE  # noqa: E402
from dp_core.config import load_scenario  # noqa: E402
from dp_core.errors import ConfigError  # noqa: E402
from dp_graph import names  # noqa: E402
from dp_graph.domain import fresh_domain_id  # noqa: E402

EPILOG = """exit codes:
  0    the run completed (summary.json written)
  2    bad arguments or scenario; nothing started
  3    a node died during the run
  4    a graph event did not come within --timeout
  5    the run finished but its bag cannot be analysed
  6    the run completed but the fault detector died during it
  7    the recorder did not hold every message within --record-timeout: the run ended
       there; its bag is closed but short; summary.json's "incomplete" lists the
       short topics (expected and recorded messages)
  130  interrupted (SIGINT/SIGTERM): every node stopped within seconds, no summary
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="dp-run",
        description="Run a scenario through the ROS 2 node graph and record it.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("scenario", help="scenario YAML file")
    parser.add_argument("--out", type=Path, help="output directory (default runs/<scenario name>)")
    parser.add_argument("--realtime", action="store_true", help="wall-clock timers instead of lock-step")
    parser.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID to use (default: a fresh one)")
    parser.add_argument("--force", action="store_true", help="replace an existing output directory")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--timeout", type=float, default=60.0, help="seconds to wait for any one graph event (default 60)"
    )
    parser.add_argument(
        "--record-timeout",
        type=float,
        metavar="S",
        help="seconds to wait for the recorder each time the run waits on it (lock-step: before each chunk "
        "of steps and each event; any run: at its end); past it the run ends with exit 7 (default: --timeout)",
    )
    parser.add_argument(
        "--namespace",
        default="",
        metavar="NS",
        help="run every node in namespace NS (e.g. vessel1); names resolve under it, /clock stays global",
    )
    parser.add_argument(
        "--viz-rate",
        type=float,
        metavar="HZ",
        help=f"markers on 'visualization' per second (default {DEFAULT_VIZ_RATE:g} in real time, 0 = off in lock-step)",
    )
    parser.add_argument(
        "--params",
        type=Path,
        metavar="FILE",
        help="YAML of node parameters over the scenario's: {node name: {parameter: value}}",
    )
    parser.add_argument(
        "--respawn",
        action="store_true",
        help=f"real time: restart {', '.join(RESPAWNED)} when one dies (at most {MAX_RESPAWNS} times each)",
    )
    parser.add_argument(
        "--cold-respawn",
        action="store_true",
        help="with --respawn: restart in a new process instead of a warm spare (slower; saves a process per node)",
    )
    parser.add_argument(
        "--nodes",
        metavar="NAME,NAME,...",
        help=f"real time: start only these nodes on this host ({', '.join(NODE_NAMES)}); "
        "the others run under a dp-run on another host",
    )
    parser.add_argument(
        "--no-timeline",
        action="store_true",
        help="with --nodes: leave set-points, faults and the start to the dp-run on another host; "
        "follow the run and end after its final step",
    )
    args = parser.parse_args(argv)
    if args.cold_respawn and not args.respawn:
        print("dp-run: --cold-respawn needs --respawn", file=sys.stderr)
        return EXIT_USAGE
    try:
        local_nodes = parse_nodes(args.nodes, args.realtime, args.no_timeline)
    except ValueError as exc:
        print(f"dp-run: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.respawn and not args.realtime:
        print("dp-run: --respawn needs --realtime (a lock-step run cannot lose a step and stay exact)", file=sys.stderr)
        return EXIT_USAGE
    try:
        namespace = names.namespace_of(args.namespace)
    except ValueError as exc:
        print(f"dp-run: --namespace: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        # A NaN deadline is never passed: every wait would be unbounded.
        print(f"dp-run: --timeout must be a positive number of seconds, got {args.timeout}", file=sys.stderr)
        return EXIT_USAGE
    if args.record_timeout is not None and not (math.isfinite(args.record_timeout) and args.record_timeout > 0):
        print(
            f"dp-run: --record-timeout must be a positive number of seconds, got {args.record_timeout}", file=sys.stderr
        )
        return EXIT_USAGE
    if args.viz_rate is not None and not (0.0 <= args.viz_rate <= 100.0):
        print(f"dp-run: --viz-rate must lie in 0..100 Hz, got {args.viz_rate}", file=sys.stderr)
        return EXIT_USAGE
    try:
        scenario = load_scenario(args.scenario)
    except ConfigError as exc:
        print(f"dp-run: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if local_nodes is not None:
        if DETECTOR[0] in local_nodes and not scenario.fault_detection:
            print(f"dp-run: --nodes: {DETECTOR[0]} runs only in a scenario with fault_detection: true", file=sys.stderr)
            return EXIT_USAGE
        if VISUALIZER[0] in local_nodes and args.viz_rate == 0:
            print(f"dp-run: --nodes: {VISUALIZER[0]} named but --viz-rate is 0", file=sys.stderr)
            return EXIT_USAGE
        if VISUALIZER[0] not in local_nodes and args.viz_rate is None:
            args.viz_rate = 0.0  # markers only on the host that names the visualizer
    try:
        extra = load_node_parameters(args.params) if args.params is not None else {}
    except ConfigError as exc:
        print(f"dp-run: --params: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        print(f"dp-run: --domain-id must lie in 0..232, got {args.domain_id}", file=sys.stderr)
        return EXIT_USAGE
    # Every check is made before anything is removed: a refused run leaves the last one in place.
    out = args.out or Path("runs") / scenario.name
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        if not args.force:
            print(f"dp-run: {out} exists; not overwriting it without --force", file=sys.stderr)
            return EXIT_USAGE
        shutil.rmtree(out) if out.is_dir() else out.unlink()
    domain_id = args.domain_id if args.domain_id is not None else fresh_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    where = f" in namespace {namespace}" if namespace else ""
    print(
        f"dp-run: {scenario.name} on ROS_DOMAIN_ID={domain_id}{where} "
        f"({'real time' if args.realtime else 'lock-step'}), output {out}",
        file=sys.stderr,
    )
    if local_nodes is not None:
        discovery = ", ".join(
            f"{k}={os.environ[k]}" for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS") if k in os.environ
        )
        print(
            f"dp-run: this host runs {', '.join(sorted(local_nodes))}"
            f"{'' if not args.no_timeline else ' (timeline on another host)'}; {discovery}",
            file=sys.stderr,
        )
    runner = Runner(
        scenario,
        out,
        domain_id,
        args.realtime,
        not args.no_progress,
        args.timeout,
        namespace=namespace,
        viz_rate=args.viz_rate,
        respawn=args.respawn,
        warm_spares=not args.cold_respawn,
        nodes=local_nodes,
        timeline=not args.no_timeline,
        extra_parameters=extra,
        record_timeout=args.record_timeout,
    )
    code = runner.run()
    if runner.abandoned:
        # A thread or process of the run is stuck (in a DDS call): the interpreter's exit would wait on it.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
