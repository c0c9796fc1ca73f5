"""The lock-step graph without ``dp-run``: five node processes started here, stepped by ``run_until``.

``dp-run`` always starts the recorder, so the recorder's cost on the step rate
cannot be seen through it. This script starts the five nodes itself, with the
parameters ``dp-run`` would give them (``dp_bringup.graph_spec.node_parameters``, except that
the simulator and the controller get no end, so the run can go on in
segments), drives the simulator with ``/dp/sim/run_until`` and publishes the
set-points with ``dp_bringup.runner_node.RunnerNode``, exactly as ``dp-run`` does.

It times segments of ``--steps`` control steps, from the first ``run_until``
call to the last reply, stepped as ``dp-run`` steps (``Runner._run_until``): in
chunks of ``--chunk`` steps, each begun only once the recorder is within
``RECORDER_MAX_LAG`` steps, so a recorder that falls behind slows the rate as
it would in a run (``--chunk 0``: one call per segment). ``median_with_drained``
also counts the wait, after a segment, until the recorder holds all of it. With ``--recorder alternate`` the
real recorder (``python -m dp_bringup.recorder``) is started before every other segment, waited
for until every topic is matched with it, and stopped after it, in the order
none, with, with, none, none, with ... so that a drift of the machine over
time falls on both sides alike.

Each node's executor loop can be chosen (``--loops name=LOOP,...``, LOOP as in
``bench/node_shim.py``; default ``module``: ``python -m MODULE``, i.e.
``dp_graph.ros.main`` with ``DP_EXECUTOR`` from the environment).

Writes one JSON object to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import threading
import time
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import yaml  # noqa: E402
from procfs import cpu_seconds, thread_cpu_seconds, vm_hwm_mb  # noqa: E402

from dp_analysis.bag import PER_STEP_TOPICS  # noqa: E402
from dp_bringup.graph_spec import NODES, node_parameters  # noqa: E402
from dp_bringup.processes import ProcessGroup  # noqa: E402
from dp_bringup.recording import RECORDER_MAX_LAG, RUN_CHUNK_STEPS  # noqa: E402
from dp_core.config import load_scenario  # noqa: E402
from dp_graph.domain import ros_env  # noqa: E402
from dp_graph.names import CONNECTIONS  # noqa: E402

HERE = Path(__file__).resolve().parent
GRAPH_NODES = [n for n in NODES if n != "recorder"]


class Graph:
    def __init__(
        self,
        scenario,
        workdir: Path,
        domain_id: int,
        loops: dict[str, str],
        timeout: float,
        overrides: dict[str, dict] | None = None,
    ):
        self.scenario = scenario
        self.workdir = workdir
        self.domain_id = domain_id
        self.loops = loops
        self.timeout = timeout
        self.group = ProcessGroup(workdir / "logs", ros_env(domain_id))
        self.procs = {}
        self.recorder = None
        self.recorder_runs = 0
        self.nice: dict[str, int] = {}
        self.cpus: dict[str, str] = {}  # name -> CPU list for taskset -c
        self.params = node_parameters(scenario, workdir / "bag-unused", realtime=False)
        # No end: the run goes on in as many segments as asked for.
        self.params["/**/vehicle_sim"]["ros__parameters"]["duration"] = 1.0e6
        self.params["/**/motion_controller"]["ros__parameters"]["stop_time"] = 0.0
        for node, values in (overrides or {}).items():
            self.params.setdefault(node, {"ros__parameters": {}})["ros__parameters"].update(values)
        self.params_file = workdir / "params.yaml"
        self.params_file.write_text(yaml.safe_dump(self.params, sort_keys=False))

    def argv(self, name: str, module: str, params_file: Path, loop: str | None = None) -> list[str]:
        loop = loop or self.loops.get(name, "module")
        ros_args = ["--ros-args", "--params-file", str(params_file)]
        nice = ["nice", "-n", str(self.nice[name])] if name in self.nice else []
        if name in self.cpus:
            nice = ["taskset", "-c", self.cpus[name], *nice]
        if loop == "module":
            return [*nice, sys.executable, "-m", module, *ros_args]
        return [*nice, sys.executable, str(HERE / "node_shim.py"), loop, module, *ros_args]

    def start(self) -> None:
        for name in GRAPH_NODES:
            self.procs[name] = self.group.start(name, self.argv(name, NODES[name], self.params_file))

    def start_recorder(self, loop: str | None = None) -> Path:
        self.recorder_runs += 1
        bag = self.workdir / f"bag-{self.recorder_runs}"
        params = json.loads(json.dumps(self.params))
        params["/**/recorder"]["ros__parameters"]["output"] = str(bag)
        pfile = self.workdir / f"params-recorder-{self.recorder_runs}.yaml"
        pfile.write_text(yaml.safe_dump(params, sort_keys=False))
        self.recorder = self.group.start(
            f"recorder-{self.recorder_runs}", self.argv("recorder", NODES["recorder"], pfile, loop)
        )
        return bag

    def stop_recorder(self) -> None:
        if self.recorder is not None:
            self.group.stop(self.recorder)
            self.recorder = None

    def check_alive(self) -> None:
        proc = self.group.crashed()
        if proc is not None:
            raise RuntimeError(f"node '{proc.name}' exited with code {proc.popen.returncode}:\n{proc.tail()}")

    def wait_for(self, predicate, what: str, timeout: float | None = None) -> None:
        deadline = time.monotonic() + (timeout or self.timeout)
        while not predicate():
            self.check_alive()
            if time.monotonic() > deadline:
                raise RuntimeError(f"timed out waiting for {what}")
            time.sleep(0.005)

    def stop(self) -> None:
        self.group.stop_all()


def ready(runner, with_recorder: bool) -> bool:
    node = runner.node
    for topic, (publisher, subscribers) in CONNECTIONS.items():
        subs = set(subscribers) if with_recorder else set(subscribers) - {"recorder"}
        topic = node.resolve_topic_name(topic)
        pubs = {i.node_name for i in node.get_publishers_info_by_topic(topic)}
        have = {i.node_name for i in node.get_subscriptions_info_by_topic(topic)}
        if publisher not in pubs or not subs <= have:
            return False
    if not runner.run_until_client.service_is_ready():
        return False
    return runner.pub_setpoint.get_subscription_count() >= (2 if with_recorder else 1)


class TopicStepper:
    """``run_until`` over the topics of ``node_shim.py``'s ``events_topic_run_until`` simulator."""

    def __init__(self, runner):
        from std_msgs.msg import UInt64

        from dp_graph import ros

        sys.path.insert(0, str(HERE))
        from node_shim import PAUSED_TOPIC, RUN_UNTIL_TOPIC

        self.msg = UInt64
        self.at = -1
        self.event = threading.Event()
        self.pub = runner.node.create_publisher(UInt64, RUN_UNTIL_TOPIC, ros.QOS_LATCHED)
        self.sub = runner.node.create_subscription(UInt64, PAUSED_TOPIC, self._on_paused, ros.QOS_LATCHED)

    def _on_paused(self, msg) -> None:
        self.at = int(msg.data)
        self.event.set()

    def ready(self) -> bool:
        return self.pub.get_subscription_count() >= 1 and self.sub.get_publisher_count() >= 1

    def request(self, k: int):
        self.event.clear()
        self.pub.publish(self.msg(data=k))


def run_until(graph: Graph, runner, k: int, stepper: TopicStepper | None = None) -> float:
    """``run_until(k)``; the seconds from the call to the reply."""
    if stepper is not None:
        t0 = time.perf_counter()
        stepper.request(k)
        deadline = time.monotonic() + graph.timeout + 60.0
        while stepper.at < k:
            stepper.event.wait(0.05)
            stepper.event.clear()
            graph.check_alive()
            if time.monotonic() > deadline:
                raise RuntimeError(f"timed out running to step {k} (topic)")
        return time.perf_counter() - t0
    done = threading.Event()
    t0 = time.perf_counter()
    future = runner.run_until(k)
    future.add_done_callback(lambda _f: done.set())
    deadline = time.monotonic() + graph.timeout + 60.0
    while not done.wait(0.05):
        graph.check_alive()
        if time.monotonic() > deadline:
            raise RuntimeError(f"timed out running to step {k}")
    dt = time.perf_counter() - t0
    reply = future.result()
    if reply is None or not reply.success:
        raise RuntimeError(f"run_until({k}) refused: {getattr(reply, 'message', None)}")
    return dt


def apply_setpoint(graph: Graph, runner, eta, k: int) -> None:
    runner.publish_setpoint(eta, k)
    graph.wait_for(runner.setpoint_acknowledged, f"the set-point at step {k} to be acknowledged")


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--scenario", required=True)
    p.add_argument("--workdir", type=Path, required=True)
    p.add_argument("--domain-id", type=int, required=True)
    p.add_argument("--steps", type=int, default=1000, help="control steps per timed segment")
    p.add_argument("--segments", type=int, default=4, help="timed segments (alternate: pairs x 2)")
    p.add_argument(
        "--warmup", type=int, default=400, help="untimed steps first (the paper's step set-point comes at 400)"
    )
    p.add_argument("--recorder", choices=["none", "alternate"], default="none")
    p.add_argument("--loops", default="", help="name=LOOP,... (LOOP: module, single, events, events_once)")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        help="node.name=VALUE (YAML value) over dp-run's parameters, e.g. fault_manager.use_sim_time=false",
    )
    p.add_argument("--nice", default="", help="name=N,...: start these nodes under nice -n N")
    p.add_argument(
        "--cpus",
        default="",
        help="name=CPUS;...: start these nodes under taskset -c CPUS (e.g. 'recorder=1;allocator=0')",
    )
    p.add_argument(
        "--chunk",
        type=int,
        default=RUN_CHUNK_STEPS,
        help="run_until in chunks of this many steps, paced to the recorder as dp-run does (0: one call per segment)",
    )
    p.add_argument(
        "--compare-loop",
        default="",
        help="with --recorder alternate: also segments with the recorder under this node_shim.py loop "
        "(e.g. recorder_before), in the order none, with, before, before, with, none, ...",
    )
    p.add_argument("--timeout", type=float, default=60.0)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)

    from dp_bringup.runner_node import RunnerNode

    scenario = load_scenario(args.scenario)
    loops = dict(item.split("=", 1) for item in args.loops.split(",") if item)
    args.workdir.mkdir(parents=True, exist_ok=True)
    overrides: dict[str, dict] = {}
    for item in args.param:
        key, _, value = item.partition("=")
        node, _, name = key.partition(".")
        overrides.setdefault(node, {})[name] = yaml.safe_load(value)
    graph = Graph(scenario, args.workdir, args.domain_id, loops, args.timeout, overrides)
    graph.nice = {k: int(v) for k, v in (item.split("=", 1) for item in args.nice.split(",") if item)}
    graph.cpus = {k: v for k, v in (item.split("=", 1) for item in args.cpus.split(";") if item)}
    topic_stepping = loops.get("vehicle_sim") == "events_topic_run_until"
    runner = None
    result: dict = {
        "loops": loops,
        "steps_per_segment": args.steps,
        "param_overrides": overrides,
        "nice": args.nice,
        "cpus": args.cpus,
    }
    try:
        t_start = time.monotonic()
        graph.start()
        runner = RunnerNode(scenario, args.domain_id)
        graph.wait_for(lambda: ready(runner, False), "the five nodes to be matched")
        stepper = None
        if topic_stepping:
            stepper = TopicStepper(runner)
            graph.wait_for(stepper.ready, "the simulator's run_until topics to be matched")
        result["startup_s"] = time.monotonic() - t_start
        schedule = dict(scenario.setpoint_schedule())
        apply_setpoint(graph, runner, schedule[0], 0)
        k = 0
        later = sorted(kk for kk in schedule if kk > 0)
        if args.warmup > 0:
            target = later[0] if later and later[0] <= args.warmup else args.warmup
            run_until(graph, runner, target, stepper)
            k = target
            if target in schedule:
                apply_setpoint(graph, runner, schedule[target], target)
            if k < args.warmup:
                run_until(graph, runner, args.warmup, stepper)
                k = args.warmup
        cpu0 = {name: cpu_seconds(proc.popen.pid) for name, proc in graph.procs.items()}
        if args.recorder == "alternate" and args.compare_loop:
            # none, with, before, before, with, none, ...: a linear drift falls on all three alike.
            block = ["none", "with", "before", "before", "with", "none"]
            order = (block * (args.segments // 6 + 1))[: max(args.segments, 3)]
        elif args.recorder == "alternate":
            order = []
            for i in range(args.segments // 2):
                order += ["none", "with"] if i % 2 == 0 else ["with", "none"]
        else:
            order = ["none"] * args.segments
        modes = ("none", "with", "before")
        recording = ("with", "before")
        rates = {m: [] for m in modes}
        drain = {m: [] for m in recording}
        drained = {m: [] for m in recording}  # steps/s of a segment counted until the recorder holds all of it
        lost = {m: [] for m in recording}
        recorder_cpu = {m: [] for m in recording}
        seg_cpu: dict[str, dict[str, list[float]]] = {m: {} for m in modes}
        # CPU per step of each thread kind of each process (recorder included), per mode.
        seg_threads: dict[str, dict[str, dict[str, list[float]]]] = {m: {} for m in modes}
        for mode in order:
            if mode in recording:
                runner.counts = {}
                graph.start_recorder(args.compare_loop if mode == "before" else None)
                graph.wait_for(lambda: ready(runner, True), "the recorder to be matched")
                # A late-joining recorder first gets the transient-local replay (the
                # last 100 messages of each per-step topic); time only once it is
                # consumed, so the segment starts with no backlog, as a dp-run does.
                replay = min(100, k)
                graph.wait_for(
                    lambda replay=replay: all(runner.counts.get(t, 0) >= replay for t in PER_STEP_TOPICS),
                    "the recorder to take the transient-local replay",
                )
                time.sleep(0.3)  # counts are published every 0.1 s; none move while paused
                base = {t: runner.counts.get(t, 0) for t in PER_STEP_TOPICS}
            rec_cpu0 = cpu_seconds(graph.recorder.popen.pid) if mode in recording else None
            watched = dict(graph.procs, **({"recorder": graph.recorder} if mode in recording else {}))
            thr0 = {name: thread_cpu_seconds(proc.popen.pid) for name, proc in watched.items()}
            seg0 = {name: cpu_seconds(proc.popen.pid) for name, proc in graph.procs.items()}
            t_seg = time.perf_counter()
            if args.chunk > 0:
                # As dp-run steps (Runner._run_until): chunks, each started only once the
                # recorder is within RECORDER_MAX_LAG steps, so a slow recorder shows in the rate.
                at = k
                while at < k + args.steps:
                    if mode in recording:
                        floor = {t: base[t] + (at - k) - RECORDER_MAX_LAG for t in PER_STEP_TOPICS}
                        graph.wait_for(
                            lambda floor=floor: all(runner.counts.get(t, 0) >= n for t, n in floor.items()),
                            f"the recorder to catch up with step {at}",
                        )
                    target = min(k + args.steps, at + args.chunk)
                    run_until(graph, runner, target, stepper)
                    at = target
            else:
                run_until(graph, runner, k + args.steps, stepper)
            dt = time.perf_counter() - t_seg
            seg1 = {name: cpu_seconds(proc.popen.pid) for name, proc in graph.procs.items()}
            thr1 = {name: thread_cpu_seconds(proc.popen.pid) for name, proc in watched.items()}
            for name, threads in thr1.items():
                per = seg_threads[mode].setdefault(name, {})
                for kind, sec in threads.items():
                    per.setdefault(kind, []).append((sec - thr0[name].get(kind, 0.0)) * 1e6 / args.steps)
            for name in seg1:
                if seg0.get(name) is not None and seg1[name] is not None:
                    seg_cpu[mode].setdefault(name, []).append((seg1[name] - seg0[name]) * 1e6 / args.steps)
            if rec_cpu0 is not None:
                rec_cpu1 = cpu_seconds(graph.recorder.popen.pid)
                if rec_cpu1 is not None:
                    recorder_cpu[mode].append((rec_cpu1 - rec_cpu0) * 1e6 / args.steps)
            k += args.steps
            rates[mode].append(args.steps / dt)
            if mode in recording:
                t0 = time.perf_counter()
                want = {t: base[t] + args.steps for t in PER_STEP_TOPICS}
                try:
                    graph.wait_for(
                        lambda want=want: all(runner.counts.get(t, 0) >= n for t, n in want.items()),
                        "the recorder to hold the segment",
                        timeout=15.0,
                    )
                except RuntimeError:
                    pass
                drain[mode].append(time.perf_counter() - t0)
                drained[mode].append(args.steps / (dt + drain[mode][-1]))
                lost[mode].append(sum(max(0, n - runner.counts.get(t, 0)) for t, n in want.items()))
                graph.stop_recorder()
        cpu1 = {name: cpu_seconds(proc.popen.pid) for name, proc in graph.procs.items()}
        result["rss_mb"] = {name: vm_hwm_mb(proc.popen.pid) for name, proc in graph.procs.items()}
        result["cpu_per_step_us"] = {
            name: (cpu1[name] - cpu0[name]) * 1e6 / (len(order) * args.steps)
            for name in graph.procs
            if cpu0[name] is not None and cpu1[name] is not None
        }
        result["steps_per_s_none"] = rates["none"]
        result["steps_per_s_with"] = rates["with"]
        result["median_none"] = statistics.median(rates["none"]) if rates["none"] else None
        result["median_with"] = statistics.median(rates["with"]) if rates["with"] else None
        result["recorder_drain_s"] = drain["with"]
        result["steps_per_s_with_drained"] = drained["with"]
        result["median_with_drained"] = statistics.median(drained["with"]) if drained["with"] else None
        result["recorder_lost"] = lost["with"]
        result["recorder_cpu_per_step_us"] = statistics.median(recorder_cpu["with"]) if recorder_cpu["with"] else None
        if args.compare_loop:
            # The same with the recorder under --compare-loop (e.g. recorder_before).
            result["compare_loop"] = args.compare_loop
            result["steps_per_s_before"] = rates["before"]
            result["median_before"] = statistics.median(rates["before"]) if rates["before"] else None
            result["median_before_drained"] = statistics.median(drained["before"]) if drained["before"] else None
            result["recorder_before_drain_s"] = drain["before"]
            result["recorder_before_lost"] = lost["before"]
            result["recorder_before_cpu_per_step_us"] = (
                statistics.median(recorder_cpu["before"]) if recorder_cpu["before"] else None
            )
        # Each node's CPU per step in the segments without and with the recorder: what
        # the recorder's extra readers cost the publishers.
        result["cpu_per_step_us_by_mode"] = {
            mode: {name: statistics.median(v) for name, v in per.items()} for mode, per in seg_cpu.items() if per
        }
        result["thread_cpu_per_step_us_by_mode"] = {
            mode: {
                name: {kind: round(statistics.median(v), 1) for kind, v in kinds.items()} for name, kinds in per.items()
            }
            for mode, per in seg_threads.items()
            if per
        }
        result["ok"] = True
    except RuntimeError as exc:
        result["ok"] = False
        result["error"] = str(exc)
    finally:
        if runner is not None:
            runner.close()
        graph.stop()
    args.out.write_text(json.dumps(result, indent=2))
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
