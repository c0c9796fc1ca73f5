"""``dp/goto`` and the geofence on a real-time graph: reached, refused, pre-empted, cancelled.

One graph (the paper's vessel at 20 Hz inside a square geofence) for the file. The action is
driven both by ``dp-setpoint --wait``, as a user would, and by an rclpy action client, to see
the pre-emption and the cancel from the client's side.
"""

from __future__ import annotations

import math
import os

import pytest

from .helpers import BIN, Probe, Processes, SpunNode, run_cli, wait_until, write_scenario

DOMAIN = 96
FENCE = [[-40.0, -40.0], [40.0, -40.0], [40.0, 40.0], [-40.0, 40.0]]


class Client(SpunNode):
    """An action client of dp/goto in the test process."""

    def __init__(self):
        from rclpy.action import ActionClient

        from dp_graph import ros
        from dp_interfaces.action import GoTo

        super().__init__(DOMAIN, "test_goto_client")
        self.GoTo = GoTo
        self.client = ActionClient(self.node, GoTo, ros.ACTION_GOTO)
        self.spin()

    def send(self, n: float, e: float, psi: float = 0.0):
        from dp_graph import ros

        goal = self.GoTo.Goal(n=n, e=e, psi=psi)
        goal.header.frame_id = "ned"
        goal.header.stamp = self.node.get_clock().now().to_msg()
        sent = ros.on_executor(self.executor, lambda: self.client.send_goal_async(goal))
        wait_until(sent.done, 20.0, "the goal's acceptance")
        handle = sent.result()
        assert handle.accepted
        return handle

    def send_burst(self, targets):
        """Send goals to ``targets`` back to back, in one task of the executor; their handles, once accepted."""

        goals = []
        for n, e in targets:
            goal = self.GoTo.Goal(n=n, e=e, psi=0.0)
            goal.header.frame_id = "ned"
            goal.header.stamp = self.node.get_clock().now().to_msg()
            goals.append(goal)

        async def burst():
            futures = [self.client.send_goal_async(g) for g in goals]
            return [await f for f in futures]

        sent = self.executor.create_task(burst)
        wait_until(sent.done, 20.0, "the burst's acceptance")
        handles = sent.result()
        assert all(h.accepted for h in handles)
        return handles


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry

    from dp_graph import ros
    from dp_interfaces.msg import SetpointResult

    tmp = tmp_path_factory.mktemp("goto")
    scenario = write_scenario(tmp / "goto.yaml", duration=900.0, geofence={"vertices_ne": FENCE})
    procs = Processes()
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN))
    probe = client = None
    try:
        procs.start(
            [BIN / "dp-run", scenario, "--realtime", "--out", tmp / "run", "--domain-id", DOMAIN, "--no-progress"],
            env=env,
        )
        probe = Probe(
            DOMAIN,
            {
                ros.TOPIC_SETPOINT_RESULT: (SetpointResult, ros.QOS_SETPOINT_RESULT),
                ros.TOPIC_SETPOINT_ACTIVE: (PoseStamped, ros.QOS_LATCHED),
                ros.TOPIC_DIAGNOSTICS: (DiagnosticArray, ros.QOS_MONITOR),
                ros.TOPIC_NAV_ODOM: (Odometry, ros.QOS_VIEW),
            },
        )
        client = Client()
        wait_until(lambda: client.client.server_is_ready(), 120.0, "the controller's dp/goto")
        # dp-run's own first set-point (the scenario's, on dp/setpoint) would pre-empt a goal sent before it.
        wait_until(
            lambda: any(a.source == "topic" for a in probe.since(ros.TOPIC_SETPOINT_RESULT)),
            60.0,
            "the scenario's first set-point to be taken",
        )
        yield probe, client
    finally:
        for node in (client, probe):
            if node is not None:
                node.close()
        leftovers = procs.reap()
        assert not leftovers, f"processes outlived the tests and had to be killed: {leftovers}"


def test_dp_setpoint_wait_follows_the_goal_until_reached(graph):
    probe, _ = graph
    done = run_cli([BIN / "dp-setpoint", "3", "2", "5", "--wait", "--position-tolerance", "0.5",
                    "--settle-time", "1", "--timeout", "120"], DOMAIN, timeout=150)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "reached" in done.stdout and "%" in done.stdout and "m to go" in done.stdout
    assert any(
        a.accepted and a.source == "action" and a.eta_ref[0] == 3.0
        for a in probe.since("dp/controller/setpoint_result")
    )


def test_a_setpoint_outside_the_geofence_is_refused_whatever_its_source(graph):
    probe, _ = graph
    held_before = probe.since("dp/controller/setpoint")[-1].pose
    topic = run_cli([BIN / "dp-setpoint", "50", "0", "0"], DOMAIN)
    assert topic.returncode == 1 and "outside the geofence" in topic.stderr
    action = run_cli([BIN / "dp-setpoint", "0", "-45", "0", "--wait", "--timeout", "20"], DOMAIN)
    assert action.returncode == 1 and "not reached: outside the geofence" in action.stderr
    refused = [a for a in probe.since("dp/controller/setpoint_result") if not a.accepted]
    assert {a.source for a in refused} >= {"topic", "action"}
    assert all("geofence" in a.reason for a in refused)

    def warned() -> bool:
        return any(
            s.name.endswith("set-point") and s.level == b"\x01" and "geofence" in s.message
            for array in probe.since("diagnostics")
            for s in array.status
        )

    wait_until(warned, 10.0, "a WARN in diagnostics naming the geofence")
    # The vessel still holds the set-point it had: nothing refused was acknowledged.
    assert probe.since("dp/controller/setpoint")[-1].pose == held_before


def _result(client, handle, what: str):
    from dp_graph import ros

    result = ros.on_executor(client.executor, handle.get_result_async)
    wait_until(result.done, 20.0, what)
    return result.result()


def test_goals_in_a_burst_end_each_and_a_refused_one_preempts_nothing(graph):
    from dp_graph import ros

    probe, client = graph
    # Two goals sent back to back, before either runs: the first must end (pre-empted), not hang.
    first, second = client.send_burst([(15.0, 0.0), (-15.0, 0.0)])
    ended = _result(client, first, "the first goal of the burst to end")
    assert not ended.result.reached and "pre-empted by a newer goal" in ended.result.reason
    # A goal outside the fence is refused and leaves the active one running.
    (refused,) = client.send_burst([(0.0, 60.0)])
    answer = _result(client, refused, "the refused goal's result")
    assert not answer.result.reached and "outside the geofence" in answer.result.reason
    # The second goal holds the set-point. The probe's copy of it may lag the action's round trips
    # under load, so wait for it; a goal run out of order would leave 15 there for good.
    wait_until(
        lambda: probe.since("dp/controller/setpoint")[-1].pose.position.x == -15.0,
        10.0,
        "the second goal of the burst as the set-point held",
    )
    # Still active: the cancel ends it as cancelled (5), where a pre-empted goal would be aborted (6).
    ros.on_executor(client.executor, second.cancel_goal_async)
    assert _result(client, second, "the cancelled goal's result").status == 5  # STATUS_CANCELED


def test_a_cancel_holds_the_pose_the_vessel_has(graph):
    probe, client = graph
    goal = client.send(20.0, 0.0)
    wait_until(lambda: probe.since("dp/nav/odom")[-1].pose.pose.position.x > 1.0, 60.0, "the vessel to get going")
    from dp_graph import ros

    ros.on_executor(client.executor, goal.cancel_goal_async)
    result = _result(client, goal, "the cancelled goal's result")
    assert result.status == 5 and result.result.reason.startswith("canceled: holding")
    wait_until(
        lambda: any(a.source == "cancel" for a in probe.since("dp/controller/setpoint_result")),
        10.0,
        "the controller's answer for the hold",
    )
    hold = [a for a in probe.since("dp/controller/setpoint_result") if a.source == "cancel"][-1]
    pose = probe.since("dp/nav/odom")[-1].pose.pose.position
    # Where the vessel was at the cancel: between the start and the target, and near where it is now.
    assert 1.0 < hold.eta_ref[0] < 20.0
    assert math.hypot(hold.eta_ref[0] - pose.x, hold.eta_ref[1] - pose.y) < 3.0
