"""The recorder alone: the real recorder node fed by a synthetic publisher at rising rates.

Starts ``python -m dp_bringup.recorder --ros-args -p output:=DIR`` (the real node,
as ``dp-run`` starts it, with its own QoS and its MCAP writer) and, in this
process, one publisher per topic on several of the graph's real topics with
their real types and the graph's per-step QoS (``dp_graph.contract.QOS_STEP``:
reliable, transient-local, depth 100). Messages are serialised once up front
and published raw (``publish(bytes)``), round-robin over the topics, paced to
the asked rate.

For each rate: publish for ``--seconds``, then wait until the recorder's own
counts (``/dp/recorder/status``) reach what was sent. A rate counts as
sustained when nothing was lost and the recorder had caught up within
``--max-lag`` seconds of the last publish (so it was keeping up, not merely
buffering in the writers' history). Rates rise until one is not sustained.

At the end the recorder is stopped (SIGINT) and the bag's ``metadata.yaml``
is read back: its per-topic counts must equal what was sent.

Writes one JSON object to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy  # noqa: E402
import yaml  # noqa: E402
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402

from dp_analysis.bag import TOPICS  # noqa: E402
from dp_bringup.processes import ProcessGroup  # noqa: E402
from dp_bringup.recorder import STATUS_TOPIC, message_class  # noqa: E402
from dp_graph import ros  # noqa: E402
from dp_graph.domain import ros_env  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from callbacks import sample_messages  # noqa: E402

#: The graph's highest-volume topics, one of each per-step message type.
BLAST_TOPICS = ["/clock", "/dp/sim/odom", "/dp/tau_uc", "/dp/thruster_cmd", "/dp/controller/status", "/dp/allocation"]


class Blaster:
    def __init__(self, domain_id: int):
        self.context = Context()
        rclpy.init(
            context=self.context, domain_id=domain_id, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO
        )
        self.node = Node("bench_blaster", context=self.context)
        names = ["bow_port", "bow_starboard", "stern_port", "stern_starboard"]
        samples = sample_messages(names, 20.0)
        self.pubs = []
        self.blobs = []
        for topic in BLAST_TOPICS:
            cls = message_class(TOPICS[topic])
            self.pubs.append(self.node.create_publisher(cls, topic, ros.QOS_STEP))
            self.blobs.append(serialize_message(samples[TOPICS[topic]]))
        self.sent = {t: 0 for t in BLAST_TOPICS}
        self.counts: dict[str, int] = {}
        self.node.create_subscription(DiagnosticStatus, STATUS_TOPIC, self._on_status, ros.QOS_LATCHED)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - shutting down
            pass

    def _on_status(self, msg):
        self.counts = {kv.key: int(kv.value) for kv in msg.values}

    def matched(self) -> bool:
        return all(p.get_subscription_count() >= 1 for p in self.pubs)

    def blast(self, rate: float, seconds: float) -> tuple[int, float]:
        """Publish ``rate`` msg/s for ``seconds``; returns (messages sent, seconds taken)."""
        n_total = int(rate * seconds)
        period = 1.0 / rate
        pubs, blobs, k = self.pubs, self.blobs, len(self.pubs)
        pc = time.perf_counter
        t0 = pc()
        i = 0
        while i < n_total:
            # Publish everything that is due, then sleep until the next one is.
            due = min(n_total, int((pc() - t0) / period) + 1)
            while i < due:
                pubs[i % k].publish(blobs[i % k])
                i += 1
            ahead = t0 + i * period - pc()
            if ahead > 0.0005:
                time.sleep(ahead)
        elapsed = pc() - t0
        per_topic = n_total // k
        for j, topic in enumerate(BLAST_TOPICS):
            self.sent[topic] += per_topic + (1 if j < n_total % k else 0)
        return n_total, elapsed

    def close(self):
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--workdir", type=Path, required=True)
    p.add_argument("--domain-id", type=int, required=True)
    p.add_argument("--rates", default="1000,2000,3000,4000,5000,6000,8000,10000")
    p.add_argument("--seconds", type=float, default=2.0)
    p.add_argument(
        "--max-lag", type=float, default=0.3, help="s after the last publish by which the recorder must hold everything"
    )
    p.add_argument("--loop", default="", help="start the recorder through bench/node_shim.py with this loop")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    args.workdir.mkdir(parents=True, exist_ok=True)
    bag = args.workdir / "bag"
    group = ProcessGroup(args.workdir / "logs", ros_env(args.domain_id))
    result: dict = {"topics": BLAST_TOPICS, "seconds_per_rate": args.seconds, "levels": [], "ok": False}
    blaster = None
    try:
        ros_args = ["--ros-args", "-p", f"output:={bag}"]
        if args.loop:
            argv_rec = [sys.executable, str(HERE / "node_shim.py"), args.loop, "dp_bringup.recorder", *ros_args]
        else:
            argv_rec = [sys.executable, "-m", "dp_bringup.recorder", *ros_args]
        result["recorder_argv"] = " ".join(argv_rec[1:])
        recorder = group.start("recorder", argv_rec)
        blaster = Blaster(args.domain_id)
        deadline = time.monotonic() + 20
        while not (blaster.matched() and blaster.counts):
            if recorder.popen.poll() is not None:
                raise RuntimeError(f"the recorder exited: {recorder.tail()}")
            if time.monotonic() > deadline:
                raise RuntimeError("the recorder never matched the blaster's publishers")
            time.sleep(0.05)
        time.sleep(0.5)
        best = 0.0
        for rate in [float(r) for r in args.rates.split(",") if r]:
            n, elapsed = blaster.blast(rate, args.seconds)
            t_end = time.perf_counter()
            want = dict(blaster.sent)
            caught_up = None
            deadline = t_end + max(3.0, args.seconds)
            while time.perf_counter() < deadline:
                counts = blaster.counts
                if all(counts.get(t, 0) >= want[t] for t in want):
                    caught_up = time.perf_counter() - t_end
                    break
                time.sleep(0.01)
            time.sleep(0.15)  # one more status period: counts beyond what was sent would be a bug
            counts = blaster.counts
            lost = sum(max(0, want[t] - counts.get(t, 0)) for t in want)
            achieved = n / elapsed
            sustained = lost == 0 and caught_up is not None and caught_up <= args.max_lag and achieved >= 0.97 * rate
            result["levels"].append(
                {
                    "rate": rate,
                    "published_per_s": achieved,
                    "sent": n,
                    "lost": lost,
                    "catch_up_s": caught_up,
                    "sustained": sustained,
                }
            )
            if sustained:
                best = max(best, achieved)
            else:
                break
        result["max_sustained_msgs_per_s"] = best
        blaster_sent = dict(blaster.sent)
        blaster.close()
        blaster = None
        group.stop(recorder)
        meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        in_bag = {e["topic_metadata"]["name"]: e["message_count"] for e in meta["topics_with_message_count"]}
        result["bag_counts"] = {t: in_bag.get(t, 0) for t in BLAST_TOPICS}
        result["sent"] = dict(blaster_sent)
        result["bag_lost"] = sum(max(0, n - result["bag_counts"][t]) for t, n in blaster_sent.items())
        result["ok"] = True
    except (RuntimeError, OSError, KeyError) as exc:
        result["error"] = str(exc)
    finally:
        if blaster is not None:
            blaster.close()
        group.stop_all()
    args.out.write_text(json.dumps(result, indent=2))
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
