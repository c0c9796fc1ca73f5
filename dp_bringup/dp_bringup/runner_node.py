"""The ROS side of ``dp-run``: a node of its own, spun in a background thread.

It checks that the graph is matched, publishes set-points and waits for their
acknowledgement, calls the simulator and the fault manager, and follows the
recorder's counts. The waiting itself is done by :mod:`dp_bringup.timeline` and :mod:`dp_bringup.recording`.
"""

from __future__ import annotations

import sys
import threading
import time
from collections import deque

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rclpy._rclpy_pybind11 import NodeNameNonExistentError
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from dp_bringup.recorder import MATCHED_KEY, STATUS_TOPIC
from dp_core import inputs
from dp_core.errors import InputError
from dp_graph import ros
from dp_interfaces.msg import ThrusterHealth
from dp_interfaces.srv import RunUntil, SetThrusterFault

#: ``--respawn``: messages kept per watched output topic (at 20 Hz, 10 s).
FLOW_DEPTH = 200


class _Node(ros.WithoutDefaultEventHandlers, Node):
    """dp-run's node: on a SingleThreadedExecutor, like the simulator."""


class RunnerNode:
    def __init__(
        self,
        scenario,
        domain_id: int,
        namespace: str = "",
        watch: dict | None = None,
        name: str = ros.NODE_RUNNER,
        follow: bool = False,
        recorder_status: bool = True,
    ):
        """``watch``: ``{topic: (message type, QoS)}`` whose flow :meth:`first_after` answers about (``--respawn``).

        ``recorder_status``: follow the recorder's counts (10 Hz). A ``--no-timeline``
        host without the recorder has no use for them, and across a slow link they
        are load the control topics would share it with.
        """
        self.scenario = scenario
        self.namespace = ros.namespace_of(namespace)
        self.context = Context()
        rclpy.init(
            context=self.context, domain_id=domain_id, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO
        )
        self.node = _Node(name, namespace=self.namespace or None, context=self.context)
        #: ``follow``: states seen on dp/sim/odom (a ``--no-timeline`` host follows the run with them).
        self.states_seen = 0
        if follow:
            from nav_msgs.msg import Odometry

            self.node.create_subscription(Odometry, ros.TOPIC_SIM_ODOM, self._on_state, ros.QOS_STEP)
        self.pub_setpoint = self.node.create_publisher(PoseStamped, ros.TOPIC_SETPOINT, ros.QOS_LATCHED)
        self.ack: PoseStamped | None = None
        self.acks = 0
        self._acks_at_restore = 0
        self.counts: dict[str, int] = {}
        self.ack_source_ns = 0
        self.rejected_status = 0  # malformed recorder status messages ignored
        self.node.create_subscription(PoseStamped, ros.TOPIC_SETPOINT_ACTIVE, self._on_ack, ros.QOS_LATCHED)
        #: resolved topic -> messages seen on the graph's latched health topics (see ``latched_seen``).
        self.latched: dict[str, int] = {}
        for topic in (ros.TOPIC_HEALTH, ros.TOPIC_SIM_HEALTH):
            resolved = self.node.resolve_topic_name(topic)
            self.latched[resolved] = 0
            self.node.create_subscription(ThrusterHealth, topic, self._counter_of(resolved), ros.QOS_LATCHED)
        #: topic -> (receipt time.monotonic(), publisher's source time ns since the epoch, message), newest last.
        self.flow: dict[str, deque] = {}
        for topic, (msg_type, qos) in (watch or {}).items():
            flow = self.flow[self.node.resolve_topic_name(topic)] = deque(maxlen=FLOW_DEPTH)
            self.node.create_subscription(msg_type, topic, self._recorder_of(flow), qos)
        if recorder_status:
            self.node.create_subscription(DiagnosticStatus, STATUS_TOPIC, self._on_recorder, ros.QOS_LATCHED)
        # dp-run's own events (node restarts) go where every other status goes, so the bag
        # holds them and dp-replay --diagnostics lists them.
        self.pub_events = self.node.create_publisher(DiagnosticArray, ros.TOPIC_DIAGNOSTICS, ros.QOS_MONITOR)
        self.run_until_client = self.node.create_client(RunUntil, ros.SRV_RUN_UNTIL)
        self.sim_failure = self.node.create_client(SetThrusterFault, ros.SRV_SIM_FAILURE)
        self.fault_manager = self.node.create_client(SetThrusterFault, ros.SRV_FAULT)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, name="dp_run-executor", daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except (rclpy.executors.ExternalShutdownException, KeyboardInterrupt):
            pass

    def _counter_of(self, resolved: str):
        def on_message(msg) -> None:
            self.latched[resolved] += 1

        return on_message

    def latched_seen(self) -> dict[str, int]:
        """Messages seen so far on the latched health topics: what the recorder must hold too."""
        return dict(self.latched)

    def _on_ack(self, msg: PoseStamped, info) -> None:
        self.ack = msg
        self.ack_source_ns = _source_ns(info)
        self.acks += 1

    @staticmethod
    def _recorder_of(flow: deque):
        def on_message(msg, info) -> None:
            flow.append((time.monotonic(), _source_ns(info), msg))

        return on_message

    def first_after(self, topic: str, source_ns: int, accept=lambda msg: True):
        """``(receipt monotonic s, message)`` of the first message on a watched topic (resolved name) published after
        ``source_ns`` (the publisher's clock, ns since the epoch) that ``accept`` takes; None if none yet."""
        for received, sent, msg in list(self.flow.get(topic, ())):
            if sent > source_ns and accept(msg):
                return received, msg
        return None

    def last(self, topic: str):
        flow = self.flow.get(topic)
        return flow[-1][2] if flow else None

    def subscriber_gids(self, node_name: str, topic: str) -> set:
        """The endpoint GIDs of ``node_name``'s subscriptions to ``topic`` in our namespace.

        A restart makes new ones.
        """
        ns = self.namespace or "/"
        infos = self.node.get_subscriptions_info_by_topic(self.node.resolve_topic_name(topic))
        return {bytes(i.endpoint_gid) for i in infos if i.node_name == node_name and i.node_namespace == ns}

    def _on_state(self, msg) -> None:
        self.states_seen += 1

    def node_names(self) -> set[str]:
        """The names of the nodes up in our namespace (on any host of the domain)."""
        ns = self.namespace or "/"
        return {name for name, node_ns in self.node.get_node_names_and_namespaces() if node_ns == ns}

    def _on_recorder(self, msg: DiagnosticStatus) -> None:
        try:
            counts = inputs.check_counts((kv.key, kv.value) for kv in msg.values)
        except InputError as exc:
            # Not the recorder's (a count that is no count): keep the last ones. Raising here
            # would end dp-run's executor thread, and with it every service call of the run.
            self.rejected_status += 1
            if self.rejected_status in (1, 10, 100, 1000, 10000):  # throttled: a flood must not flood the terminal
                print(
                    f"dp-run: ignored a malformed {STATUS_TOPIC} ({self.rejected_status} so far): {exc}",
                    file=sys.stderr,
                )
            return
        self.counts = counts

    # ------------------------------------------------------------ graph

    def graph_ready(self, connections: dict) -> bool:
        """Every node up in our namespace, every connection matched both ways, every service answering."""
        return not self.graph_missing(connections, first_only=True)

    def graph_missing(self, connections: dict, first_only: bool = False) -> list[str]:
        """What :meth:`graph_ready` still waits for, one phrase each (a start-up time-out names them)."""
        node = self.node
        ns = self.namespace or "/"
        missing = []
        for topic, (publisher, subscribers) in connections.items():
            resolved = node.resolve_topic_name(topic)
            pubs = {i.node_name for i in node.get_publishers_info_by_topic(resolved) if i.node_namespace == ns}
            subs = {i.node_name for i in node.get_subscriptions_info_by_topic(resolved) if i.node_namespace == ns}
            if publisher not in pubs:
                missing.append(f"{resolved} has no publisher {publisher}")
            absent = sorted(set(subscribers) - subs)
            if absent:
                missing.append(f"{resolved} lacks subscriber(s) {', '.join(absent)}")
            if missing and first_only:
                return missing
        for client in (self.sim_failure, self.fault_manager, self.run_until_client):
            if not client.service_is_ready():
                missing.append(f"service {client.srv_name} not ready")
        try:
            services = {name for name, _ in node.get_service_names_and_types_by_node(ros.NODE_ALLOCATOR, ns)}
        except NodeNameNonExistentError:
            services = set()  # the allocator itself is not in the graph (yet)
        if node.resolve_service_name(ros.SRV_ALLOCATOR_CONFIG) not in services:
            missing.append(
                f"service {node.resolve_service_name(ros.SRV_ALLOCATOR_CONFIG)} not offered by {ros.NODE_ALLOCATOR}"
            )
        missing += self._diagnostics_missing(connections)
        if missing and first_only:
            return missing
        # Our own set-point publisher matched with the controller and the recorder,
        # and the recorder's counts reaching us (they are what the run's end waits on).
        matched = self.pub_setpoint.get_subscription_count()
        if matched < 2:
            missing.append(f"our {self.pub_setpoint.topic_name} publisher matched by {matched} of 2 subscribers")
        if not self.counts:
            missing.append("no recorder status received yet")
        if missing and not first_only:
            missing.append(f"nodes seen: {', '.join(sorted(self.node_names())) or 'none'}")
        return missing

    def _diagnostics_missing(self, connections: dict) -> list[str]:
        """Every node of ``connections`` publishing ``diagnostics``, and the recorder matched with each publisher.

        ``diagnostics`` is volatile: what a node publishes before the recorder's subscription
        has matched it is lost, and a lock-step node publishes its first at step 0. The
        recorder's own count (its status) is the proof, not our view of the graph.
        """
        node = self.node
        ns = self.namespace or "/"
        topic = node.resolve_topic_name(ros.TOPIC_DIAGNOSTICS)
        nodes = {n for publisher, subscribers in connections.values() for n in (publisher, *subscribers)}
        nodes.discard(ros.NODE_RUNNER)
        infos = node.get_publishers_info_by_topic(topic)
        publishing = {i.node_name for i in infos if i.node_namespace == ns}
        absent = sorted(nodes - publishing)
        if absent:
            return [f"{topic} has no publisher(s) {', '.join(absent)}"]
        if ros.NODE_RECORDER not in nodes or not self.counts:
            return []  # no recorder in this run's graph, or its status (checked below) not yet here
        matched = self.counts.get(MATCHED_KEY.format(topic=topic), 0)
        if matched < len(infos):
            return [f"the recorder matched {matched} of the {len(infos)} publishers of {topic}"]
        return []

    # ------------------------------------------------------------ actions

    def publish_setpoint(self, eta, k: int) -> None:
        msg = ros.pose_stamped(eta, ros.step_stamp(k, self.scenario.control_rate))
        self._sent = msg
        self.pub_setpoint.publish(msg)

    def setpoint_acknowledged(self) -> bool:
        """The controller has echoed the set-point sent last (its stamp and pose)."""
        ack = self.ack
        return ack is not None and ack.header.stamp == self._sent.header.stamp and ack.pose == self._sent.pose

    def report(self, level, message: str, values: dict) -> None:
        """One ``<ns>/dp_run: restarts`` status on ``diagnostics`` (recorded), stamped now."""
        fq = self.node.get_fully_qualified_name().lstrip("/")
        status = DiagnosticStatus(
            level=level, name=f"{fq}: restarts", message=message, hardware_id=self.namespace.strip("/") or "dp"
        )
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.pub_events.publish(msg)

    def restore_setpoint(self) -> bool:
        """Send the last acknowledged set-point again (to a restarted controller); False if there was none."""
        if self.ack is None:
            return False
        msg = PoseStamped(header=self.ack.header, pose=self.ack.pose)
        self._sent = msg
        self._acks_at_restore = self.acks
        self.pub_setpoint.publish(msg)
        return True

    def setpoint_restored(self) -> bool:
        ack = self.ack
        return self.acks > self._acks_at_restore and ack.pose == self._sent.pose

    def drop_detector_gate(self) -> None:
        """Tell the simulator to go on without the fault detector (it died)."""
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        client = self.node.create_client(SetParameters, f"{ros.NODE_SIM}/set_parameters")  # in our namespace
        value = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=False)
        client.call_async(SetParameters.Request(parameters=[Parameter(name="detector_gate", value=value)]))

    def run_until(self, k: int):
        return self.run_until_client.call_async(RunUntil.Request(step=k))

    def recorded_at_least(self, expected: dict[str, int]) -> bool:
        counts = self.counts
        return all(counts.get(topic, 0) >= n for topic, n in expected.items())

    def recorded_sim_time(self) -> float:
        n = self.counts.get(self.node.resolve_topic_name(ros.TOPIC_SIM_ODOM), 0)
        return max(0, n - 1) / self.scenario.control_rate

    def close(self, timeout: float = 4.0) -> bool:
        """End the spin and the node within ``timeout`` s; False if that did not finish (left to the process's exit).

        In a thread of its own: a DDS call stuck on a congested link must not hold up the
        main thread, which has node processes to stop and signals to answer.
        """
        worker = threading.Thread(target=self._close, name="dp_run-close", daemon=True)
        worker.start()
        worker.join(timeout)
        return not worker.is_alive()

    def _close(self) -> None:
        # Stop the spin thread before anything it uses is destroyed.
        self.executor.shutdown(timeout_sec=1.0)
        self.thread.join(timeout=1.0)
        if self.thread.is_alive():
            # A spin that missed the executor's shutdown: shutting the context down ends it;
            # destroying the node under a live spin would block for ever.
            rclpy.shutdown(context=self.context)
            self.thread.join(timeout=1.0)
        self.node.destroy_node()
        if self.context.ok():
            rclpy.shutdown(context=self.context)


def _source_ns(info) -> int:
    """The publisher's send time of a message (rmw ``source_timestamp``, ns since the epoch); 0 if not given."""
    try:
        return int(info["source_timestamp"])
    except (KeyError, TypeError, ValueError):
        return 0
