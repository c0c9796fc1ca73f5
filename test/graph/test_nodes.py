"""Node-level tests: real node classes in this process, on an executor spun in a thread."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
import threading

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from dp_control.allocator import AllocatorNode
from dp_control.fault_detector import FaultDetectorNode
from dp_control.motion_controller import MotionControllerNode
from dp_graph import ros
from dp_interfaces.msg import AllocationStatus, ControllerStatus, FaultDetectorStatus, ThrusterCommand
from dp_interfaces.srv import SetAllocatorConfig

from .helpers import wait_until


class Harness:
    """One context with the node under test and a test node, spun in a thread."""

    def __init__(self, domain_id, node_class, overrides):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = node_class(context=self.context, parameter_overrides=overrides)
        self.test = rclpy.create_node("tester", context=self.context)
        self.got: dict[str, list] = {}
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.test)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def listen(self, topic, msg_type, qos=ros.QOS_STEP):
        self.got[topic] = []
        self.test.create_subscription(msg_type, topic, self.got[topic].append, qos)

    def publisher(self, topic, msg_type, qos=ros.QOS_STEP):
        pub = self.test.create_publisher(msg_type, topic, qos)
        wait_until(lambda: pub.get_subscription_count() > 0, 10, f"a subscriber on {topic}")
        return pub

    def call(self, srv_type, name, request):
        client = self.test.create_client(srv_type, name)
        wait_until(client.service_is_ready, 10, f"service {name}")
        future = client.call_async(request)
        wait_until(future.done, 10, f"a reply from {name}")
        return future.result()

    def close(self):
        self.executor.shutdown(timeout_sec=2.0)
        self.thread.join(timeout=5.0)
        self.node.destroy_node()
        self.test.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def allocator(domain_id):
    h = Harness(domain_id, AllocatorNode, [Parameter("lockstep", value=True), Parameter("control_rate", value=20.0)])
    h.listen(ros.TOPIC_ALLOCATION, AllocationStatus)
    h.listen(ros.TOPIC_THRUSTER_CMD, ThrusterCommand)
    yield h
    h.close()


def _wrench(k, X, Y, N):
    msg = WrenchStamped()
    msg.header.stamp = ros.step_stamp(k, 20.0)
    msg.wrench = ros.wrench((X, Y, N))
    return msg


def test_allocator_holds_last_safe_command_on_nan(allocator):
    pub = allocator.publisher(ros.TOPIC_TAU_UC, WrenchStamped)
    status = allocator.got[ros.TOPIC_ALLOCATION]
    pub.publish(_wrench(0, float("nan"), 0.0, 0.0))
    wait_until(lambda: len(status) == 1, 10, "a status for the bad input")
    assert status[0].rejected_inputs == 1 and list(status[0].force) == [0.0] * 4  # none yet: zero thrust
    pub.publish(_wrench(1, 100.0, -50.0, 10.0))
    wait_until(lambda: len(status) == 2, 10, "a status for the good input")
    good = list(status[1].force)
    assert status[1].alpha == 1.0 and any(abs(f) > 1 for f in good)
    pub.publish(_wrench(2, 1.0, float("inf"), 0.0))
    wait_until(lambda: len(status) == 3, 10, "a status for the second bad input")
    assert status[2].rejected_inputs == 2 and list(status[2].force) == good  # the last safe command, held
    assert all(math.isfinite(f) for m in allocator.got[ros.TOPIC_THRUSTER_CMD] for f in m.force)
    # A saturating demand is scaled, and reported as such.
    pub.publish(_wrench(3, 2000.0, 0.0, 0.0))
    wait_until(lambda: len(status) == 4, 10, "a status for a saturating input")
    assert status[3].saturated and 0.0 < status[3].alpha < 1.0
    assert max(abs(f) for f in status[3].force) == pytest.approx(150.0)


def test_allocator_config_service_refuses_underactuated(allocator):
    refused = allocator.call(
        SetAllocatorConfig, ros.SRV_ALLOCATOR_CONFIG, SetAllocatorConfig.Request(healthy=[False, True, False, True])
    )
    assert not refused.success and "rank(B) = 2" in refused.message and list(refused.healthy) == [True] * 4
    wrong = allocator.call(
        SetAllocatorConfig, ros.SRV_ALLOCATOR_CONFIG, SetAllocatorConfig.Request(healthy=[True, False])
    )
    assert not wrong.success and list(wrong.healthy) == [True] * 4
    ok = allocator.call(
        SetAllocatorConfig, ros.SRV_ALLOCATOR_CONFIG, SetAllocatorConfig.Request(healthy=[True, True, False, True])
    )
    assert ok.success and list(ok.healthy) == [True, True, False, True]
    assert list(ok.b_pinv[6:9]) == [0.0, 0.0, 0.0] and ok.condition_number == pytest.approx(7.1443, rel=1e-4)
    pub = allocator.publisher(ros.TOPIC_TAU_UC, WrenchStamped)
    pub.publish(_wrench(0, 100.0, 100.0, 10.0))
    wait_until(lambda: allocator.got[ros.TOPIC_THRUSTER_CMD], 10, "a command")
    assert allocator.got[ros.TOPIC_THRUSTER_CMD][0].force[2] == 0.0


@pytest.fixture
def controller(domain_id):
    h = Harness(domain_id, MotionControllerNode, [Parameter("lockstep", value=False)])
    h.listen(ros.TOPIC_CONTROLLER_STATUS, ControllerStatus)
    h.listen(ros.TOPIC_SETPOINT_ACTIVE, PoseStamped, ros.QOS_LATCHED)
    yield h
    h.close()


def _odom(psi=0.0, quaternion=None, x=0.0):
    msg = ros.odometry((x, 0.0, psi), (0.0, 0.0, 0.0), ros.step_stamp(0, 20.0))
    if quaternion is not None:
        q = msg.pose.pose.orientation
        q.x, q.y, q.z, q.w = quaternion
    return msg


def test_controller_rejects_bad_odometry_and_setpoints(controller):
    odom = controller.publisher(ros.TOPIC_NAV_ODOM, Odometry)
    setpoint = controller.publisher(ros.TOPIC_SETPOINT, PoseStamped, ros.QOS_LATCHED)
    status = controller.got[ros.TOPIC_CONTROLLER_STATUS]
    acks = controller.got[ros.TOPIC_SETPOINT_ACTIVE]

    sp = PoseStamped()
    sp.header.frame_id = "ned"
    sp.pose.position.x = 5.0
    sp.pose.orientation.w = 1.0
    setpoint.publish(sp)
    wait_until(lambda: acks, 10, "the set-point acknowledgement")

    odom.publish(_odom(x=1.0))
    wait_until(lambda: len(status) == 1, 10, "a demand")
    good = status[0].tau_uc.force.x
    assert good > 0 and status[0].rejected_inputs == 0 and list(status[0].eta_ref) == [5.0, 0.0, 0.0]

    odom.publish(_odom(quaternion=(0.0, 0.0, 0.0, 0.0)))  # zero quaternion
    odom.publish(_odom(quaternion=(0.0, 0.0, 0.5, 0.5)))  # not unit length
    odom.publish(_odom(x=float("nan")))
    wait_until(lambda: len(status) == 4, 10, "three held demands")
    assert [m.rejected_inputs for m in status[1:]] == [1, 2, 3]
    assert all(m.tau_uc.force.x == good for m in status[1:])  # the last safe command, held

    for bad in ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.9, 0.9)):
        sp = PoseStamped()
        sp.header.frame_id = "ned"
        sp.pose.position.x = 9.0
        sp.pose.orientation.x, sp.pose.orientation.y, sp.pose.orientation.z, sp.pose.orientation.w = bad
        setpoint.publish(sp)
    nan = PoseStamped()
    nan.pose.position.y = float("nan")
    nan.pose.orientation.w = 1.0
    setpoint.publish(nan)
    # A good one after them on the same topic: once it is acknowledged, the bad ones were judged.
    sp = PoseStamped()
    sp.header.frame_id = "ned"
    sp.pose.position.x = 7.0
    sp.pose.orientation.w = 1.0
    setpoint.publish(sp)
    wait_until(lambda: len(acks) == 2, 10, "the second good set-point's acknowledgement")
    assert [a.pose.position.x for a in acks] == [5.0, 7.0]  # the bad ones were never taken
    odom.publish(_odom(x=1.0))
    wait_until(lambda: len(status) == 5, 10, "a demand after the bad set-points")
    assert status[4].rejected_inputs == 6 and list(status[4].eta_ref) == [7.0, 0.0, 0.0]


OUT_OF_RANGE = [
    ("dp_control.allocator", "watchdog_timeout", "100.0", "60"),
    ("dp_control.motion_controller", "control_rate", "0.0", "0.1"),
    ("dp_sim.vehicle_sim", "sim_substeps", "0", "1"),
    ("dp_sim.vehicle_sim", "command_timeout", "0.0", "0.01"),
    ("dp_sim.vehicle_sim", "command_timeout", "61.0", "60"),
    ("dp_control.fault_detector", "cusum_threshold", "0.0", "0.1"),
    ("dp_control.fault_detector", "forgetting", "1.5", "1.0"),
    ("dp_control.fault_detector", "delay_steps", "1", ">= 2"),
    ("dp_control.fault_detector", "min_samples", "500", "window (400)"),
    ("dp_control.fault_detector", "feedback_present", "maybe", "true, false or vehicle"),
]

#: ``python -m MODULE --ros-args -p NAME:=VALUE`` for each case, each in a process of its own: forked
#: from one interpreter that imported rclpy, numpy and the nodes' dependencies once, so that each case
#: costs a fork and not an interpreter start-up. The child runs the module as ``python -m`` does
#: (``__main__``, the same argv) and exits with its code; its stderr is collected per case.
FORKED_MAINS = textwrap.dedent(r"""
    import importlib, json, os, runpy, sys, tempfile, traceback

    cases = json.loads(sys.argv[1])
    for module in {m for m, _, _ in cases}:
        importlib.import_module(module)  # the dependencies, once (the module itself runs anew below)
    results = []
    for module, parameter, value in cases:
        with tempfile.TemporaryFile() as err:
            sys.stdout.flush()
            sys.stderr.flush()
            pid = os.fork()
            if pid == 0:
                code = 1
                try:
                    os.dup2(err.fileno(), 2)
                    sys.modules.pop(module)
                    sys.argv = [module, "--ros-args", "-p", f"{parameter}:={value}"]
                    runpy.run_module(module, run_name="__main__", alter_sys=True)
                    code = 0
                except SystemExit as exc:
                    code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
                except BaseException:
                    traceback.print_exc()
                finally:
                    sys.stderr.flush()
                    os._exit(code)
            _, status = os.waitpid(pid, 0)
            err.seek(0)
            results.append([os.waitstatus_to_exitcode(status), err.read().decode(errors="replace")])
    print(json.dumps(results))
""")


def test_out_of_range_parameter_exits_nonzero(domain_id):
    """Every OUT_OF_RANGE case: exit 2, the parameter and its range named on stderr."""
    cases = [(m, p, v) for m, p, v, _ in OUT_OF_RANGE]
    done = subprocess.run(
        [sys.executable, "-c", FORKED_MAINS, json.dumps(cases)],
        capture_output=True,
        text=True,
        timeout=120,
        stdin=subprocess.DEVNULL,
    )
    assert done.returncode == 0, done.stderr
    results = json.loads(done.stdout.splitlines()[-1])
    assert len(results) == len(OUT_OF_RANGE)
    wrong = [
        (module, parameter, value, returncode, stderr)
        for (module, parameter, value, range_text), (returncode, stderr) in zip(OUT_OF_RANGE, results)
        if not (returncode == 2 and parameter in stderr and range_text in stderr)
    ]
    assert not wrong, wrong


def realtime_allocator(domain_id, control_rate: float = 20.0, **parameters) -> Harness:
    """An allocator node on wall-clock timers, with ``parameters`` over its defaults."""
    overrides = [Parameter("lockstep", value=False), Parameter("control_rate", value=control_rate)]
    return Harness(domain_id, AllocatorNode, overrides + [Parameter(k, value=v) for k, v in parameters.items()])


def test_realtime_watchdog_commands_zero_thrust(domain_id):
    # No fault manager here: allocate at once (health_wait 0).
    h = realtime_allocator(domain_id, 50.0, watchdog_timeout=0.1, health_wait=0.0)
    try:
        h.listen(ros.TOPIC_ALLOCATION, AllocationStatus)
        h.listen(ros.TOPIC_THRUSTER_CMD, ThrusterCommand)
        pub = h.publisher(ros.TOPIC_TAU_UC, WrenchStamped)
        pub.publish(_wrench(0, 200.0, 0.0, 0.0))
        status = h.got[ros.TOPIC_ALLOCATION]
        wait_until(lambda: status and not status[0].watchdog_tripped, 10, "the first allocation")
        assert any(abs(f) > 1 for f in status[0].force)
        # No fresh demand: within a few periods the watchdog takes over and says so.
        wait_until(lambda: any(m.watchdog_tripped for m in status), 10, "the watchdog")
        tripped = next(m for m in status if m.watchdog_tripped)
        assert list(tripped.force) == [0.0] * 4
        # The drives get the zero too: the command is another topic, which may arrive after the status.
        commands = h.got[ros.TOPIC_THRUSTER_CMD]
        wait_until(lambda: commands and list(commands[-1].force) == [0.0] * 4, 5, "zero thrust commanded to the drives")
        # A fresh demand ends it.
        mark = len(status)
        pub.publish(_wrench(1, 200.0, 0.0, 0.0))
        wait_until(
            lambda: any(not m.watchdog_tripped and any(abs(f) > 1 for f in m.force) for m in status[mark:]),
            10,
            "recovery",
        )
    finally:
        h.close()


def _health(names, effectiveness):
    from dp_interfaces.msg import ThrusterHealth

    msg = ThrusterHealth(
        names=list(names),
        effectiveness=[float(e) for e in effectiveness],
        healthy=[e > 0.0 for e in effectiveness],
        fully_actuated=True,
    )
    return msg


def test_realtime_allocator_takes_the_accommodation_from_health_until_configured(domain_id):
    """A restarted allocator (dp-run --respawn) allocates without a failed thruster from its first step on."""
    from dp_interfaces.msg import ThrusterHealth

    h = realtime_allocator(domain_id)
    try:
        h.listen(ros.TOPIC_ALLOCATION, AllocationStatus)
        accommodated = [1.0, 1.0, 0.0, 1.0]
        # Latched, as the fault manager publishes it: the sample reaches the allocator with the match.
        health = h.publisher(ros.TOPIC_HEALTH, ThrusterHealth, ros.QOS_LATCHED)
        health.publish(_health(h.node.names, accommodated))
        wait_until(lambda: h.node.accommodation.effectiveness == accommodated, 10, "the allocator to adopt the health")
        pub = h.publisher(ros.TOPIC_TAU_UC, WrenchStamped)
        pub.publish(_wrench(0, 100.0, 100.0, 10.0))
        status = h.got[ros.TOPIC_ALLOCATION]
        wait_until(lambda: status, 10, "an allocation")
        assert list(status[0].effectiveness) == accommodated and status[0].force[2] == 0.0
        # Underactuating health is refused and counted; the state stays.
        h.node.on_health(_health(h.node.names, [0.0, 1.0, 0.0, 1.0]))
        assert h.node.accommodation.effectiveness == accommodated and h.node.rejections.count == 1
        # Once the fault manager configures it, the service is the authority: health is not followed.
        ok = h.call(SetAllocatorConfig, ros.SRV_ALLOCATOR_CONFIG, SetAllocatorConfig.Request(healthy=[True] * 4))
        assert ok.success
        h.node.on_health(_health(h.node.names, accommodated))
        assert h.node.accommodation.effectiveness == [1.0] * 4
    finally:
        h.close()


def test_realtime_allocator_holds_zero_thrust_until_it_knows_the_accommodation(domain_id):
    """A restarted allocator never commands a failed thruster: until the latched health reaches it, it
    commands zero thrust and says so; with no announcement at all, it allocates with every thruster
    once ``health_wait`` is over."""
    from dp_interfaces.msg import ThrusterHealth

    h = realtime_allocator(domain_id, health_wait=30.0)
    try:
        h.listen(ros.TOPIC_ALLOCATION, AllocationStatus)
        h.listen(ros.TOPIC_THRUSTER_CMD, ThrusterCommand)
        status, commands = h.got[ros.TOPIC_ALLOCATION], h.got[ros.TOPIC_THRUSTER_CMD]
        pub = h.publisher(ros.TOPIC_TAU_UC, WrenchStamped)
        for k in range(3):
            pub.publish(_wrench(k, 100.0, 100.0, 10.0))
        wait_until(lambda: len(status) >= 3 and len(commands) >= 3, 10, "three reports while it waits")
        assert all(m.watchdog_tripped and list(m.force) == [0.0] * 4 for m in status)
        assert all(list(c.force) == [0.0] * 4 for c in commands)
        assert h.node.held_demands == 3
        accommodated = [1.0, 1.0, 0.0, 1.0]
        health = h.publisher(ros.TOPIC_HEALTH, ThrusterHealth, ros.QOS_LATCHED)
        health.publish(_health(h.node.names, accommodated))
        wait_until(lambda: h.node.awaiting_since_ns is None, 10, "the health to end the hold")
        mark = len(status)
        pub.publish(_wrench(3, 100.0, 100.0, 10.0))
        wait_until(lambda: len(status) > mark, 10, "an allocation after the health")
        first = status[mark]
        assert not first.watchdog_tripped and list(first.effectiveness) == accommodated
        assert first.force[2] == 0.0 and any(abs(f) > 1.0 for f in first.force)
    finally:
        h.close()

    # No fault manager at all: past health_wait it allocates with every thruster.
    h = realtime_allocator(domain_id, health_wait=0.2)
    try:
        h.listen(ros.TOPIC_ALLOCATION, AllocationStatus)
        status = h.got[ros.TOPIC_ALLOCATION]
        pub = h.publisher(ros.TOPIC_TAU_UC, WrenchStamped)
        started = h.node.awaiting_since_ns
        wait_until(
            lambda: h.node.get_clock().now().nanoseconds - started > 0.2e9, 10, "health_wait to pass"
        )  # a predicate on the node's own clock, not a sleep
        pub.publish(_wrench(0, 100.0, 100.0, 10.0))
        wait_until(lambda: status, 10, "an allocation")
        assert not status[0].watchdog_tripped and list(status[0].effectiveness) == [1.0] * 4
        assert abs(status[0].force[2]) > 1.0  # stern_port too
        assert h.node.held_demands == 0
    finally:
        h.close()


def test_fault_manager_resends_a_stuck_force_to_a_restarted_allocator(domain_id):
    """The health message has no known force: on an allocator restart the fault manager sends it again."""
    from dp_control.fault_manager import FaultManagerNode
    from dp_interfaces.msg import ThrusterHealth
    from dp_interfaces.srv import SetThrusterFault

    params = [Parameter("lockstep", value=False), Parameter("control_rate", value=20.0)]
    h = Harness(domain_id, AllocatorNode, params)
    h.listen(ros.TOPIC_HEALTH, ThrusterHealth, ros.QOS_LATCHED)
    h.listen(ros.TOPIC_ALLOCATION, AllocationStatus, ros.QOS_MONITOR)
    fm = FaultManagerNode(context=h.context, parameter_overrides=params)
    h.executor.add_node(fm)
    allocator = h.node
    try:
        pub = h.publisher(ros.TOPIC_TAU_UC, WrenchStamped)
        k = 0

        def step():
            nonlocal k
            pub.publish(_wrench(k, 50.0, 20.0, 5.0))
            k += 1
            return False

        # Real time: the fault manager announces no health until the allocator's first report has
        # told it the state (a restarted fault manager must not claim "all healthy" over a live one).
        health = h.got[ros.TOPIC_HEALTH]
        wait_until(lambda: step() or health, 10, "the fault manager's first health, learned from the allocator")
        assert list(health[-1].effectiveness) == [1.0] * 4
        reply = h.call(
            SetThrusterFault,
            ros.SRV_FAULT,
            SetThrusterFault.Request(
                thruster="stern_port", failed=True, kind="stuck", stuck_force=40.0, use_stuck_force=True
            ),
        )
        assert reply.success, reply.message
        assert allocator.accommodation.known_force[2] == 40.0
        wait_until(lambda: list(health[-1].effectiveness) == [1.0, 1.0, 0.0, 1.0], 10, "the accommodated health")
        # Allocations from the old allocator without stern_port, counted up to step 3 at least: the
        # fault manager (on the same topic, the same QoS) sees the step count that the restart resets.
        allocations = h.got[ros.TOPIC_ALLOCATION]
        mark = len(allocations)
        wait_until(
            lambda: (
                step() or any(m.step >= 3 and list(m.effectiveness) == [1.0, 1.0, 0.0, 1.0] for m in allocations[mark:])
            ),
            10,
            "allocations after the fault",
        )
        # The restart: a new allocator in its place, with the fault manager's latched health only.
        h.executor.remove_node(allocator)
        allocator.destroy_node()
        allocator = h.node = AllocatorNode(context=h.context, parameter_overrides=params)
        h.executor.add_node(allocator)
        wait_until(
            lambda: step() or allocator.accommodation.known_force[2] == 40.0,
            10,
            "the stuck force back in the restarted allocator",
        )
        assert allocator.accommodation.effectiveness == [1.0, 1.0, 0.0, 1.0] and fm.resyncs == 1
    finally:
        h.executor.remove_node(fm)
        fm.destroy_node()
        h.close()


# ---------------------------------------------------------------- fault detector


def _detector_data(steps: int):
    """A healthy, consistent record of ``steps`` steps: commands, the forces that acted, the states.

    The paper's vehicle in still water under a constant command, integrated by
    the core's plant, so that both channels see data a healthy vehicle gives.
    """
    from dp_core.config import load_vehicle
    from dp_core.plant import Plant

    vehicle = load_vehicle(ros.DEFAULT_VEHICLE)
    plant = Plant(vehicle.model, vehicle.thrusters)
    u = (60.0, -40.0, 30.0, -20.0)
    states = [(plant.eta, plant.nu)]
    forces = []
    for _ in range(steps):
        forces.append(plant.step(u, 1.0 / 20.0, 10))
        states.append((plant.eta, plant.nu))
    return u, forces, states


def _thrusters(k, values):
    msg = ThrusterCommand()
    msg.header.stamp = ros.step_stamp(k, 20.0)
    msg.force = [float(v) for v in values]
    return msg


def test_detector_bad_input_is_counted_never_detected(domain_id):
    """NaN feedback, wrong thruster counts, stale feedback and NaN odometry: counted, reported, no detection.

    Each bad input, read naively, looks like a fault: NaN or a missing entry as
    0 N is a total failure, a stale all-zero feedback too.
    """
    h = Harness(
        domain_id,
        FaultDetectorNode,
        [
            Parameter("lockstep", value=True),
            Parameter("control_rate", value=20.0),
            Parameter("feedback_present", value="true"),
        ],
    )
    try:
        h.listen(ros.TOPIC_FDI_STATUS, FaultDetectorStatus)
        status = h.got[ros.TOPIC_FDI_STATUS]
        cmd = h.publisher(ros.TOPIC_THRUSTER_CMD, ThrusterCommand)
        force = h.publisher(ros.TOPIC_SIM_FORCE, ThrusterCommand)
        odom = h.publisher(ros.TOPIC_NAV_ODOM, Odometry)
        steps = 100  # 5 s: past channel 2's warm-up (2 s), so both channels are live
        u, forces, states = _detector_data(steps)
        nan = float("nan")
        bad_force = {10: (nan, nan, nan, nan), 20: (0.0, 0.0, 0.0), 70: (0.0, 0.0, nan, 0.0, 0.0)}
        bad_cmd = {30: (60.0, -40.0, 30.0)}
        expected_rejections = 0
        for k in range(steps):
            eta, nu = states[k]
            msg = ros.odometry(eta, nu, ros.step_stamp(k, 20.0))
            if k == 60:
                msg.twist.twist.linear.x = nan
                expected_rejections += 1
            odom.publish(msg)
            cmd.publish(_thrusters(k, bad_cmd.get(k, u)))
            force.publish(_thrusters(k, bad_force.get(k, forces[k])))
            expected_rejections += (k in bad_force) + (k in bad_cmd)
            if k == 50:
                wait_until(lambda: status and status[-1].step == 49, 20, "the status of step 49")
                # Step 45's feedback again, long after it was used, saying every thruster gives 0 N.
                force.publish(_thrusters(45, (0.0,) * 4))
                expected_rejections += 1
        eta, nu = states[steps]
        odom.publish(ros.odometry(eta, nu, ros.step_stamp(steps, 20.0)))
        wait_until(lambda: status and status[-1].step == steps - 1, 30, f"the status of step {steps - 1}")
        assert [m.step for m in status] == list(range(steps)), "a step was skipped or repeated"
        assert all(m.detections == 0 for m in status)
        assert all(list(m.state) == ["ok"] * 4 for m in status), [
            list(m.state) for m in status if list(m.state) != ["ok"] * 4
        ][:3]
        assert status[-1].rejected_inputs == expected_rejections == 6
        # Each is counted on the step it arrived with (stale: when it arrived), and the count never falls.
        counts = [m.rejected_inputs for m in status]
        assert counts == sorted(counts) and counts[9] == 0 and counts[10] == 1
    finally:
        h.close()


def test_nodes_on_the_single_threaded_executor_wait_on_no_default_event_handlers(domain_id):
    """The simulator, the fault manager and dp-run's node add no QoS-event handler of rclpy's to their wait set.

    Messages still flow, and a handler the caller asks for is kept.
    """
    from rclpy.event_handler import PublisherEventCallbacks
    from rclpy.node import Node

    from dp_bringup.runner_node import _Node as RunnerRosNode
    from dp_control.fault_manager import FaultManagerNode
    from dp_sim.vehicle_sim import VehicleSimNode

    for node_class in (VehicleSimNode, FaultManagerNode, RunnerRosNode):
        assert issubclass(node_class, ros.WithoutDefaultEventHandlers), node_class

    class Lean(ros.WithoutDefaultEventHandlers, Node):
        pass

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        plain, lean = Node("plain", context=context), Lean("lean", context=context)
        plain_handlers = len(list(plain.waitables))
        plain.create_publisher(PoseStamped, "p", ros.QOS_STEP)
        assert len(list(plain.waitables)) > plain_handlers  # rclpy's defaults, which the mixin leaves out
        got = []
        start = len(list(lean.waitables))
        pub = lean.create_publisher(PoseStamped, "lean_topic", ros.QOS_STEP)
        lean.create_subscription(PoseStamped, "lean_topic", got.append, ros.QOS_STEP)
        assert len(list(lean.waitables)) == start
        lean.create_publisher(
            PoseStamped, "asked", ros.QOS_STEP, event_callbacks=PublisherEventCallbacks(incompatible_qos=print)
        )
        assert len(list(lean.waitables)) > start  # the callbacks given are used as given
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(lean)
        pub.publish(PoseStamped())
        wait_until(lambda: executor.spin_once(timeout_sec=0.1) or got, 10, "the message through the lean node")
    finally:
        rclpy.shutdown(context=context)
