"""``recorder`` node: every topic of the graph and ``/clock`` into a rosbag2 bag in MCAP storage.

Names are resolved in the node's namespace and recorded resolved
(``/vessel1/dp/sim/odom`` under ``-r __ns:=/vessel1``); ``dp-replay`` reads
bags of any namespace. Subscriptions are raw (the CDR bytes go to disk
untouched), reliable, and as deep as a lock-step run can ever fall behind.
Counts per topic are published on ``dp/recorder/status``
(diagnostic_msgs/DiagnosticStatus, transient-local) so that a runner can wait
until everything published has been recorded. Beside them, for each volatile
topic, ``matched <topic>`` counts the publishers its subscription has matched:
what a volatile publisher sends before that match never reaches the bag, so a
runner waits for it before the run begins. Topics under ``dp/`` that
appear later are discovered and recorded too.
"""

from __future__ import annotations

import gc
import importlib
import sys
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.node import Node

from dp_analysis.bag import BagWriter
from dp_graph import ros
from dp_graph.diagnostics import Diagnostics

STATUS_TOPIC = ros.TOPIC_RECORDER_STATUS
#: Deeper than any backlog a lock-step run builds (a few messages per topic).
QOS_RECORD = ros.reliable_qos(10000, transient_local=True)
#: For topics that outside tools may publish volatile (a user's set-point).
QOS_RECORD_VOLATILE = ros.reliable_qos(10000, transient_local=False)
#: Volatile publishers are common for these (diagnostics, markers, a user's set-point).
VOLATILE_TOPICS = {*ros.VOLATILE_TOPICS, ros.TOPIC_DIAGNOSTICS, ros.TOPIC_VISUALIZATION}
#: Status key of the publishers matched on a volatile topic (a space: never a topic name).
MATCHED_KEY = "matched {topic}"


def message_class(msgtype: str):
    """``pkg/msg/Name`` to its Python class."""
    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


class RecorderNode(Node):
    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        output = ros.declare(self, "output", "", "bag directory to create (must not exist)")
        self.discover = ros.declare(self, "discover", True, "also record /dp/ topics that appear later")
        run_info = ros.declare(
            self, "run_info", "", "JSON run description stored as custom data 'dp_run' in metadata.yaml"
        )
        detection = ros.declare(
            self, "fault_detection", False, "also record the fault detector's topics from the start (the run has one)"
        )
        at_sea = ros.declare(self, "at_sea", False, "also record the sea's topics from the start (the run has waves)")
        self.lockstep = ros.declare_common(self, vehicle=False, rate=False)["lockstep"]
        if not output:
            raise ValueError("parameter 'output' (bag directory) is required")
        self.bag = BagWriter(Path(output), custom_data={"dp_run": run_info} if run_info else None)
        self._subs = {}
        # Whether the bag's receive times follow /clock (use_sim_time), kept current.
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self._volatile = {self.resolve_topic_name(t) for t in VOLATILE_TOPICS}
        self._prefix = self.resolve_topic_name("dp") + "/"
        self._status_topic = self.resolve_topic_name(STATUS_TOPIC)
        # Lock-step: once per second of sim time, on the recorded /clock (see _record), as the
        # stepping nodes do: a short run can end before a wall-clock timer's first tick.
        self.diagnostics = Diagnostics(self, lockstep=self.lockstep)
        for topic, msgtype in ros.topics_for(detection, at_sea).items():
            if topic not in ros.ON_DEMAND_TOPICS:
                self._record(self.resolve_topic_name(topic), msgtype)
        self._on_demand = {self.resolve_topic_name(t) for t in ros.ON_DEMAND_TOPICS}
        self.diagnostics.add("recording", self._diagnose)
        self.pub_status = self.create_publisher(DiagnosticStatus, STATUS_TOPIC, ros.QOS_LATCHED)
        self.create_timer(0.1, self._publish_status)
        if self.discover:
            self.create_timer(0.5, self._discover)
        self.get_logger().info(f"recording {len(self._subs)} topics to {output}")
        # A full collection walks every object of rclpy and the typestore (~50 000;
        # 80-170 ms measured here): set up is done, so keep them out of its way.
        gc.collect()
        gc.freeze()

    def _record(self, topic: str, msgtype: str) -> None:
        self.bag.add_topic(topic, msgtype)
        clock = self.get_clock()
        write = self.bag.write
        time_ns = time.time_ns

        def callback(data: bytes, topic=topic) -> None:
            # Without sim time the node's clock is the system clock (rcl's ROS_TIME is
            # CLOCK_REALTIME): read it directly, a tenth of the cost of clock.now().
            write(topic, clock.now().nanoseconds if self._sim_time else time_ns(), data)

        if self.lockstep and topic == ros.CLOCK:
            record = callback

            def callback(data: bytes) -> None:  # noqa: F811 - the clock's: record, then tick the diagnostics
                record(data)
                stamp = ros.raw_stamp_ns(data)
                if stamp is not None:
                    self.diagnostics.tick(stamp)

        qos = QOS_RECORD_VOLATILE if topic in self._volatile else QOS_RECORD
        self._subs[topic] = self.create_subscription(message_class(msgtype), topic, callback, qos, raw=True)

    def _on_parameters_set(self, parameters) -> None:
        for parameter in parameters:
            if parameter.name == "use_sim_time":
                self._sim_time = bool(parameter.value)

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            wanted = topic.startswith(self._prefix) or topic in self._on_demand
            # Hidden topics (a part of the name starts with "_": an action's feedback and status)
            # are plumbing, as ros2 bag leaves them out by default; their types are not messages.
            wanted = wanted and not any(part.startswith("_") for part in topic.split("/"))
            if wanted and topic not in self._subs and topic != self._status_topic and len(types) == 1:
                try:
                    self._record(topic, types[0])
                    self.get_logger().info(f"discovered and recording {topic} ({types[0]})")
                except (ImportError, AttributeError, ValueError) as exc:
                    self.get_logger().warning(f"cannot record {topic}: {exc}", throttle_duration_sec=10.0)

    def _publish_status(self) -> None:
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name="recorder", message=str(self.bag.path))
        status.values = [KeyValue(key=t, value=str(n)) for t, n in self.bag.counts.items()]
        status.values += [
            KeyValue(key=MATCHED_KEY.format(topic=t), value=str(sub.get_publisher_count()))
            for t, sub in self._subs.items()
            if t in self._volatile
        ]
        self.pub_status.publish(status)

    def _diagnose(self, status) -> None:
        counts = self.bag.counts
        status.summary(status.OK, f"recording {len(counts)} topics to {self.bag.path}")
        status.add("topics", len(counts))
        status.add("messages", sum(counts.values()))

    def close(self) -> None:
        self.bag.close()

    def destroy_node(self):
        # Drain what is already delivered, then write the index, summary and metadata.yaml.
        self.close()
        return super().destroy_node()


def main(argv=None) -> int:
    # Its callbacks are all short and alike: run them in one C++ loop (ros.spin).
    return ros.main(RecorderNode, argv, loop="events", batched=True)


if __name__ == "__main__":
    sys.exit(main())
