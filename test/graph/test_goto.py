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


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped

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
    # The vessel still holds the last good set-point (3, 2).
    acks = probe.since("dp/controller/setpoint")
    assert acks and math.isclose(acks[-1].pose.position.x, 3.0)


def test_a_new_goal_preempts_the_last_and_a_cancel_holds_the_pose(graph):
    from dp_graph import ros

    probe, client = graph
    first = client.send(20.0, 0.0)
    second = client.send(-20.0, 0.0)
    result = ros.on_executor(client.executor, first.get_result_async)
    wait_until(result.done, 20.0, "the first goal's result")
    assert not result.result().result.reached
    assert "pre-empted by a newer goal" in result.result().result.reason
    canceled = ros.on_executor(client.executor, second.cancel_goal_async)
    wait_until(canceled.done, 20.0, "the cancel's answer")
    result = ros.on_executor(client.executor, second.get_result_async)
    wait_until(result.done, 20.0, "the cancelled goal's result")
    assert result.result().status == 5  # action_msgs/GoalStatus.STATUS_CANCELED
    assert result.result().result.reason.startswith("canceled: holding")
    held = probe.since("dp/controller/setpoint")[-1]
    assert -20.0 < held.pose.position.x < 20.0, "a cancel holds where the vessel is, not the goal's target"
