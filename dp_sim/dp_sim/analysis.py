"""Reading a recorded run back as numpy arrays: ``load_run(bag) -> RunData``.

Needs no ROS graph and no ``dp_interfaces`` package: messages are decoded
from the definitions embedded in the bag.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from dp_core.rundata import RunData
from dp_sim.bag import BagError, check_bag

#: Topics a full analysis needs, and what each gives.
REQUIRED = {
    "/dp/sim/odom": "positions and velocities",
    "/dp/controller/status": "set-points and velocity references",
    "/dp/allocation": "tau_uc, tau_d, alpha and commanded forces",
    "/dp/sim/thruster_force": "applied forces",
}


def custom_data(bag: Path) -> dict:
    """The run description the recorder stores in ``metadata.yaml`` (scenario, rate, limits)."""
    meta = yaml.safe_load((Path(bag) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    raw = (meta.get("custom_data") or {}).get("dp_run")
    return json.loads(raw) if raw else {}


def read_messages(bag: Path, topics=None) -> tuple[dict[str, list], dict[str, int]]:
    """Decode every message (or those of ``topics``) in recorded order: ``{topic: [msg, ...]}`` and counts."""
    check_bag(bag)
    try:
        with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.EMPTY)) as reader:
            wanted = [c for c in reader.connections if topics is None or c.topic in topics]
            counts = {c.topic: c.msgcount for c in reader.connections}
            out = defaultdict(list)
            for connection, _t, raw in reader.messages(connections=wanted):
                out[connection.topic].append(reader.deserialize(raw, connection.msgtype))
    except BagError:
        raise
    except Exception as exc:  # rosbags raises several types for a damaged file
        raise BagError(f"{bag}: cannot read the bag ({exc}); if the recorder was killed, run dp-replay --repair {bag}") from None
    return dict(out), counts


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _by_step(messages) -> list:
    """Per-step messages in step order, one per step (a repeat of a step keeps the last)."""
    return list({m.step: m for m in sorted(messages, key=lambda m: m.step)}.values())


def missing_topics(messages: dict, required=REQUIRED) -> list[str]:
    return [t for t in required if not messages.get(t)]


def load_run(bag: Path | str) -> RunData:
    """The run recorded in ``bag`` as a :class:`RunData` of numpy arrays (SI units, radians).

    Raises BagError listing the topics that are missing.
    """
    bag = Path(bag)
    messages, _ = read_messages(bag, set(REQUIRED))
    missing = missing_topics(messages)
    if missing:
        raise BagError(f"{bag}: missing topics needed for the analysis: " + ", ".join(f"{t} ({REQUIRED[t]})" for t in missing))
    info = custom_data(bag)
    odom = sorted(messages["/dp/sim/odom"], key=_stamp)
    status = _by_step(messages["/dp/controller/status"])
    alloc = _by_step(messages["/dp/allocation"])
    force = sorted(messages["/dp/sim/thruster_force"], key=_stamp)
    n_steps = min(len(status), len(alloc), len(force), len(odom) - 1)
    names = tuple(alloc[0].names) if alloc else tuple(info.get("names", ()))
    rate = float(info.get("control_rate", 0.0)) or (1.0 / (_stamp(odom[1]) - _stamp(odom[0])))
    L = np.array(info.get("lower", [-math.inf] * len(names)), dtype=float)
    U = np.array(info.get("upper", [math.inf] * len(names)), dtype=float)

    def wrench(w):
        return (w.force.x, w.force.y, w.torque.z)

    eta = np.array([(m.pose.pose.position.x, m.pose.pose.position.y, _yaw(m.pose.pose.orientation)) for m in odom])
    nu = np.array([(m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.angular.z) for m in odom])
    return RunData(
        scenario=info.get("scenario", bag.name),
        dt=1.0 / rate,
        names=names,
        L=L,
        U=U,
        t=np.array([_stamp(m) for m in odom[: n_steps + 1]]),
        eta=eta[: n_steps + 1],
        nu=nu[: n_steps + 1],
        eta_ref=np.array([list(m.eta_ref) for m in status[:n_steps]], dtype=float).reshape(n_steps, 3),
        nu_ref=np.array([list(m.nu_ref) for m in status[:n_steps]], dtype=float).reshape(n_steps, 3),
        tau_uc=np.array([wrench(m.tau_uc) for m in alloc[:n_steps]], dtype=float).reshape(n_steps, 3),
        tau_d=np.array([wrench(m.tau_d) for m in alloc[:n_steps]], dtype=float).reshape(n_steps, 3),
        alpha=np.array([m.alpha for m in alloc[:n_steps]], dtype=float),
        u_cmd=np.array([list(m.force) for m in alloc[:n_steps]], dtype=float).reshape(n_steps, len(names)),
        u_applied=np.array([list(m.force) for m in force[:n_steps]], dtype=float).reshape(n_steps, len(names)),
        healthy=np.array([list(m.healthy) for m in alloc[:n_steps]], dtype=bool).reshape(n_steps, len(names)),
    )
