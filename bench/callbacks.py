"""In-process CPU cost of each node's per-step callbacks, and of (de)serialising each message type.

The node classes are constructed with rclpy as they are (parameters from the
same file ``dp-run`` writes, ``dp_bringup.graph_spec.node_parameters``) and their
callbacks are called directly on prebuilt messages, timed with
``time.perf_counter``. Publishing inside a callback is part of its cost (the
publishers exist; nobody is subscribed, so no transport work beyond the
writer's). No executor, no transport, no take: those are in the hop latency.

Writes one JSON object to ``--out``: ``callback_us`` (name -> median µs per
call), ``callback_mean_us``, ``part_us`` (pieces of a callback timed alone, median µs),
``serialize_us``/``deserialize_us`` (type -> median µs per call) and
``message_bytes`` (type -> CDR size).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
import yaml  # noqa: E402
from geometry_msgs.msg import PoseStamped, WrenchStamped  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from dp_analysis.bag import PER_STATE_TOPICS, PER_STEP_TOPICS, TOPICS  # noqa: E402
from dp_bringup.graph_spec import node_parameters  # noqa: E402
from dp_core.config import load_scenario  # noqa: E402
from dp_graph import ros  # noqa: E402
from dp_interfaces.msg import AllocationStatus, ControllerStatus, ThrusterCommand, ThrusterHealth  # noqa: E402


def timed(fn, args_list) -> list[float]:
    """µs of each call ``fn(*args)`` over ``args_list``."""
    out = []
    pc = time.perf_counter
    for args in args_list:
        t0 = pc()
        fn(*args)
        out.append((pc() - t0) * 1e6)
    return out


def stats(samples: list[float], warmup: int = 0) -> tuple[float, float]:
    s = samples[warmup:]
    return statistics.median(s), statistics.fmean(s)


def batch_us(fn, n: int, repeats: int = 5) -> float:
    """Median µs of ``n * repeats`` single calls of ``fn()``, each timed alone.

    The median of single calls, not the mean of a batch: a preemption by
    another process lands in a few samples and does not move the median.
    """
    pc = time.perf_counter
    samples = []
    for _ in range(n * repeats):
        t0 = pc()
        fn()
        samples.append(pc() - t0)
    return statistics.median(samples) * 1e6


def sample_messages(names, rate):
    """One realistic message of every recorded type."""
    n = len(names)
    stamp = ros.step_stamp(123, rate)
    odom = ros.odometry((1.0, 2.0, 0.3), (0.1, 0.05, 0.01), stamp)
    odom.header.stamp = stamp
    wrench = WrenchStamped()
    wrench.header.stamp = stamp
    wrench.header.frame_id = ros.BODY_FRAME
    wrench.wrench = ros.wrench((120.0, -80.0, 30.0))
    cmd = ThrusterCommand()
    cmd.header = wrench.header
    cmd.names = list(names)
    cmd.force = [100.0, -50.0, 25.0, -12.5][:n] + [0.0] * max(0, n - 4)
    status = ControllerStatus()
    status.header = wrench.header
    status.step = 123
    status.eta_ref = [20.0, 20.0, 1.57]
    status.e_p = [1.0, 2.0, 0.1]
    status.nu_ref = [0.3, 0.2, 0.05]
    status.x = [10.0, 5.0, 1.0]
    status.tau_uc = wrench.wrench
    alloc = AllocationStatus()
    alloc.header = wrench.header
    alloc.step = 123
    alloc.names = list(names)
    alloc.alpha = 0.8
    alloc.tau_uc = wrench.wrench
    alloc.tau_d = wrench.wrench
    alloc.force = cmd.force
    alloc.healthy = [True] * n
    alloc.anti_windup = True
    alloc.saturated = True
    alloc.b_pinv = [0.1] * (3 * n)
    health = ThrusterHealth()
    health.header = wrench.header
    health.names = list(names)
    health.healthy = [True] * n
    health.fully_actuated = True
    pose = PoseStamped()
    pose.header.stamp = stamp
    pose.header.frame_id = ros.WORLD_FRAME
    pose.pose.orientation.w = 1.0
    return {
        "rosgraph_msgs/msg/Clock": Clock(clock=stamp),
        "nav_msgs/msg/Odometry": odom,
        "geometry_msgs/msg/WrenchStamped": wrench,
        "dp_interfaces/msg/ThrusterCommand": cmd,
        "dp_interfaces/msg/ControllerStatus": status,
        "dp_interfaces/msg/AllocationStatus": alloc,
        "dp_interfaces/msg/ThrusterHealth": health,
        "geometry_msgs/msg/PoseStamped": pose,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--scenario", required=True)
    p.add_argument("--calls", type=int, default=2000, help="calls per callback")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)

    scenario = load_scenario(args.scenario)
    rate = scenario.control_rate
    tmp = Path(tempfile.mkdtemp(prefix="dp-bench-cb-"))
    params = node_parameters(scenario, tmp / "bag", realtime=False)
    params["/**/vehicle_sim"]["ros__parameters"]["duration"] = 1.0e6
    params["/**/motion_controller"]["ros__parameters"]["stop_time"] = 0.0
    pfile = tmp / "params.yaml"
    pfile.write_text(yaml.safe_dump(params, sort_keys=False))
    rclpy.init(args=["callbacks", "--ros-args", "--params-file", str(pfile)])

    from dp_bringup.recorder import RecorderNode
    from dp_control.allocator import AllocatorNode
    from dp_control.motion_controller import MotionControllerNode
    from dp_control.navigation import NavigationNode
    from dp_sim.vehicle_sim import VehicleSimNode

    M = args.calls
    W = min(200, M // 10)  # warm-up calls left out of the statistics
    result: dict = {"calls": M, "callback_us": {}, "callback_mean_us": {}, "part_us": {}}
    rng = np.random.default_rng(7)
    try:
        # ---------------------------------------------------------- vehicle_sim
        sim = VehicleSimNode()
        names = sim.names
        sim._published = True  # the state of t_0 is out ...
        sim._limit = 10**12  # ... and the clock runs free: each command steps and publishes
        cmds = []
        for k in range(M):
            m = ThrusterCommand()
            m.header.stamp = ros.step_stamp(k, rate)
            m.header.frame_id = ros.BODY_FRAME
            m.names = names
            m.force = rng.uniform(-150.0, 150.0, len(names)).tolist()
            cmds.append((m,))
        samples = timed(sim.on_command, cmds)
        result["callback_us"]["vehicle_sim.on_command"], result["callback_mean_us"]["vehicle_sim.on_command"] = stats(
            samples, W
        )
        u = tuple(cmds[0][0].force)
        result["part_us"][f"vehicle_sim.plant_step_rk4x{sim.substeps}"] = batch_us(
            lambda: sim.plant.step(u, sim.dt, sim.substeps), 500
        )
        result["part_us"]["vehicle_sim.publish_state"] = batch_us(sim._publish_state, 500)

        # ---------------------------------------------------------- navigation
        nav = NavigationNode()
        odom_bytes = serialize_message(ros.odometry((1.0, 2.0, 0.3), (0.1, 0.05, 0.01), ros.step_stamp(5, rate)))
        samples = timed(nav.on_odom, [(odom_bytes,)] * M)
        result["callback_us"]["navigation.on_odom"], result["callback_mean_us"]["navigation.on_odom"] = stats(
            samples, W
        )

        # ---------------------------------------------------------- motion_controller
        ctrl = MotionControllerNode()
        odoms, taus = [], []
        for k in range(M + 1):
            eta = (0.01 * k, -0.02 * k, 0.001 * k)
            nu = (0.1, 0.05, 0.01)
            odoms.append(ros.odometry(eta, nu, ros.step_stamp(k, rate)))
            w = WrenchStamped()
            w.header.stamp = ros.step_stamp(k, rate)
            w.header.frame_id = ros.BODY_FRAME
            w.wrench = ros.wrench((50.0, -20.0, 5.0))
            taus.append(w)
        ctrl.on_odom(odoms[0])  # step 0: no tau_d needed
        t_tau, t_odom = [], []
        pc = time.perf_counter
        for k in range(1, M + 1):
            t0 = pc()
            ctrl.on_tau_d(taus[k - 1])
            t1 = pc()
            ctrl.on_odom(odoms[k])
            t2 = pc()
            t_tau.append((t1 - t0) * 1e6)
            t_odom.append((t2 - t1) * 1e6)
        if ctrl._steps != M + 1:
            raise RuntimeError(f"the controller computed {ctrl._steps} steps, not {M + 1}")
        (
            result["callback_us"]["motion_controller.on_tau_d"],
            result["callback_mean_us"]["motion_controller.on_tau_d"],
        ) = stats(t_tau, W)
        result["callback_us"]["motion_controller.on_odom"], result["callback_mean_us"]["motion_controller.on_odom"] = (
            stats(t_odom, W)
        )
        eta_ref = ctrl.eta_ref
        result["part_us"]["motion_controller.demand"] = batch_us(
            lambda: ctrl.controller.demand(eta_ref, (1.0, 2.0, 0.3), (0.1, 0.05, 0.01)), 2000
        )
        result["part_us"]["motion_controller.state_of"] = batch_us(lambda: ros.state_of(odoms[1]), 2000)

        # ---------------------------------------------------------- allocator
        alloc = AllocatorNode()
        tau_msgs = []
        for k in range(M):
            w = WrenchStamped()
            w.header.stamp = ros.step_stamp(k, rate)
            w.header.frame_id = ros.BODY_FRAME
            w.wrench = ros.wrench(rng.normal(0.0, [300.0, 300.0, 60.0]).tolist())
            tau_msgs.append((w,))
        samples = timed(alloc.on_tau_uc, tau_msgs)
        result["callback_us"]["allocator.on_tau_uc"], result["callback_mean_us"]["allocator.on_tau_uc"] = stats(
            samples, W
        )
        tau = (100.0, -50.0, 10.0)
        result["part_us"]["allocator.allocate"] = batch_us(lambda: alloc.allocator.allocate(tau, True), 5000)
        a = alloc.allocator.allocate(tau, True)
        result["part_us"]["allocator._publish"] = batch_us(lambda: alloc._publish(a, tau_msgs[0][0].header.stamp), 500)

        # ---------------------------------------------------------- recorder
        samples_msgs = sample_messages(names, rate)
        rec_params = [rclpy.parameter.Parameter("output", value=str(tmp / "bag-callbacks"))]
        rec = RecorderNode(parameter_overrides=rec_params)
        per_step = list(PER_STEP_TOPICS) + list(PER_STATE_TOPICS)
        blobs = {t: serialize_message(samples_msgs[TOPICS[t]]) for t in per_step}
        rec_samples = []
        for _ in range(M // len(per_step) + 1):
            for t in per_step:
                cb = rec._subs[t].callback
                t0 = pc()
                cb(blobs[t])
                rec_samples.append((pc() - t0) * 1e6)
        result["callback_us"]["recorder.write"], result["callback_mean_us"]["recorder.write"] = stats(rec_samples, W)
        result["recorder_messages_per_step"] = len(per_step)
        rec.destroy_node()

        # ---------------------------------------------------------- serialisation
        result["serialize_us"] = {}
        result["deserialize_us"] = {}
        result["message_bytes"] = {}
        for msgtype, msg in samples_msgs.items():
            cls = type(msg)
            data = serialize_message(msg)
            short = msgtype.split("/")[-1]
            result["serialize_us"][short] = batch_us(lambda msg=msg: serialize_message(msg), 2000)
            result["deserialize_us"][short] = batch_us(lambda data=data, cls=cls: deserialize_message(data, cls), 2000)
            result["message_bytes"][short] = len(data)
        # Which message types go over which topic per step (publishes per step).
        result["per_step_publishes"] = {t: TOPICS[t].split("/")[-1] for t in per_step}
        for node in (sim, nav, ctrl, alloc):
            node.destroy_node()
    finally:
        rclpy.shutdown()
    args.out.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
