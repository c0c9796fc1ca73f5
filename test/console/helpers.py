"""What the console's tests share: a fake backend, a way to run a client against an app, and a tiny bag.

No ROS: the app is served by aiohttp's test server on a free port of 127.0.0.1, driven by
``asyncio.run`` (pytest-asyncio is not used), and the bag is written with the project's
:class:`dp_analysis.bag.BagWriter`, its messages built from the typestore's definitions.
"""

from __future__ import annotations

import asyncio
import json
import math
from pathlib import Path

import numpy as np
from aiohttp.test_utils import TestClient, TestServer

from dp_analysis.bag import BagWriter, typestore
from dp_console.alarms import AlarmStore
from dp_console.app import make_app
from dp_console.backend import Backend, Outcome, eta_entry
from dp_console.security import RateLimiter
from dp_graph import names

TOKEN = "master-token-for-tests-0123456789abcdef"
#: A limiter that never limits, for the tests that are about something else.
UNLIMITED = {"rate_per_s": 1e6, "burst": 10**6}


class FakeBackend(Backend):
    """A backend that records every command and answers with ``outcome``."""

    def __init__(self, mode: str = "live", pose=(0.0, 0.0, 0.0), outcome: Outcome | None = None):
        self.mode = mode
        self.alarms = AlarmStore()
        self.names = ["bow", "stern"]
        self.calls: list[tuple] = []
        self.outcome = outcome or Outcome(True, "accepted by the fake graph")
        self.pose = pose
        self.t = 0.0
        self._version = 1
        self.closed = False

    def set_pose(self, n: float, e: float, psi: float, t: float) -> None:
        self.pose, self.t = (n, e, psi), t
        self._version += 1

    def thruster_names(self) -> list[str]:
        return list(self.names)

    def state(self) -> dict:
        return {
            "mode": self.mode,
            "namespace": "",
            "t": self.t,
            "stamp_wall_ms": None,
            "pose": None if self.pose is None else eta_entry(self.pose),
            "alarms": self.alarms.list(),
            "thrusters": [{"name": name} for name in self.names],
            "nan_field": math.nan,
        }

    def version(self) -> int:
        return self._version + self.alarms.version

    def current_pose(self):
        return self.pose

    async def goto(self, n, e, psi) -> Outcome:
        self.calls.append(("goto", n, e, psi))
        return self.outcome

    async def hold(self) -> Outcome:
        self.calls.append(("hold",))
        return self.outcome

    async def set_in_service(self, name, in_service) -> Outcome:
        self.calls.append(("set_in_service", name, in_service))
        return self.outcome

    def close(self) -> None:
        self.closed = True


def app_for(backend: Backend, **kwargs):
    kwargs.setdefault("token", TOKEN)
    kwargs.setdefault("rate_limit", RateLimiter(**UNLIMITED))
    return make_app(backend, **kwargs)


def with_client(app, test):
    """Run ``await test(client)`` against ``app`` served on 127.0.0.1; its result."""

    async def main():
        async with TestClient(TestServer(app)) as client:
            return await test(client)

    return asyncio.run(main())


def bearer(token: str = TOKEN) -> dict:
    return {"Authorization": f"Bearer {token}"}


async def post(client, path: str, body=None, headers=None, raw: str | None = None):
    """POST ``body`` as JSON (or ``raw`` text); ``(status, decoded answer)``."""
    data = raw if raw is not None else json.dumps(body if body is not None else {})
    res = await client.post(path, data=data, headers=headers or {})
    return res.status, await res.json()


# ---------------------------------------------------------------- a tiny bag

_DTYPES = {
    "float64": np.float64,
    "float32": np.float32,
    "bool": np.bool_,
    "byte": np.uint8,
    "char": np.uint8,
    "uint8": np.uint8,
    "int8": np.int8,
    "uint16": np.uint16,
    "int16": np.int16,
    "uint32": np.uint32,
    "int32": np.int32,
    "uint64": np.uint64,
    "int64": np.int64,
}


def message(store, msgtype: str, **fields):
    """A message of ``msgtype`` with every field at its default (zeros, empty) except ``fields``."""
    _consts, defs = store.fielddefs[msgtype]
    values = {}
    for name, (kind, spec) in defs:
        if name in fields:
            value = fields[name]
            if kind.name in ("ARRAY", "SEQUENCE") and spec[0][0].name == "BASE" and spec[0][1][0] != "string":
                value = np.asarray(value, dtype=_DTYPES[spec[0][1][0]])
            values[name] = value
        elif kind.name == "NAME":
            values[name] = message(store, spec)
        elif kind.name == "BASE":
            values[name] = "" if spec[0] == "string" else (False if spec[0] == "bool" else 0)
            if spec[0] in ("float64", "float32"):
                values[name] = 0.0
        elif kind.name == "ARRAY":
            item, size = spec
            if item[0].name == "BASE" and item[1][0] != "string":
                values[name] = np.zeros(size, dtype=_DTYPES[item[1][0]])
            else:
                values[name] = [message(store, item[1]) for _ in range(size)]
        else:
            item, _bound = spec
            values[name] = (
                np.array([], dtype=_DTYPES[item[1][0]]) if item[0].name == "BASE" and item[1][0] != "string" else []
            )
    return store.types[msgtype](**values)


def _header(store, t: float, frame: str = "base_link"):
    sec = math.floor(t)
    stamp = message(store, "builtin_interfaces/msg/Time", sec=int(sec), nanosec=int(round((t - sec) * 1e9)))
    return message(store, "std_msgs/msg/Header", stamp=stamp, frame_id=frame)


def _quaternion(store, psi: float):
    return message(store, "geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(psi / 2), w=math.cos(psi / 2))


def _wrench(store, x, y, n):
    return message(
        store,
        "geometry_msgs/msg/Wrench",
        force=message(store, "geometry_msgs/msg/Vector3", x=x, y=y, z=0.0),
        torque=message(store, "geometry_msgs/msg/Vector3", x=0.0, y=0.0, z=n),
    )


#: The tiny bag's run: 10 Hz for 4 s; the vessel moves north at 2 m/s and east at -1 m/s, turning 0.1 rad/s.
BAG_RATE = 10.0
BAG_STEPS = 40
BAG_NAMES = ["bow", "stern"]


def bag_eta(t: float) -> tuple[float, float, float]:
    return (2.0 * t, -1.0 * t, 0.1 * t)


def write_bag(path: Path) -> Path:
    """A lock-step run's bag as dp-run records it, in small: odometry, status, allocation, forces,
    a thruster failure at 1.0 s, and diagnostics (a WARN 0.3-0.6 s, an ERROR raised at 0.5 s, cleared at 1.5 s)."""
    store = typestore()
    topics = {
        names.resolve(t): names.TOPICS[t]
        for t in (
            names.TOPIC_SIM_ODOM,
            names.TOPIC_CONTROLLER_STATUS,
            names.TOPIC_ALLOCATION,
            names.TOPIC_SIM_FORCE,
            names.TOPIC_SIM_HEALTH,
            names.TOPIC_DIAGNOSTICS,
        )
    }
    info = {
        "scenario": "tiny",
        "control_rate": BAG_RATE,
        "duration": BAG_STEPS / BAG_RATE,
        "allocation": "scaled",
        "names": BAG_NAMES,
        "lower": [-100.0, -50.0],
        "upper": [100.0, 50.0],
        "positions": [[1.0, 0.0], [-1.0, 0.0]],
        "mode": "lockstep",
        "namespace": "",
        "current": {"speed": 0.5, "direction_deg": 90.0},
    }
    writer = BagWriter(path, topics, custom_data={"dp_run": json.dumps(info)})

    def write(topic: str, t: float, msg) -> None:
        writer.write(names.resolve(topic), int(round(t * 1e9)), store.serialize_cdr(msg, msg.__msgtype__))

    for k in range(BAG_STEPS + 1):
        t = k / BAG_RATE
        n, e, psi = bag_eta(t)
        pose = message(
            store,
            "geometry_msgs/msg/Pose",
            position=message(store, "geometry_msgs/msg/Point", x=n, y=e, z=0.0),
            orientation=_quaternion(store, psi),
        )
        twist = message(
            store,
            "geometry_msgs/msg/Twist",
            linear=message(store, "geometry_msgs/msg/Vector3", x=2.0, y=-1.0, z=0.0),
            angular=message(store, "geometry_msgs/msg/Vector3", x=0.0, y=0.0, z=0.1),
        )
        odom = message(
            store,
            "nav_msgs/msg/Odometry",
            header=_header(store, t, "ned"),
            child_frame_id="base_link",
            pose=message(store, "geometry_msgs/msg/PoseWithCovariance", pose=pose),
            twist=message(store, "geometry_msgs/msg/TwistWithCovariance", twist=twist),
        )
        write(names.TOPIC_SIM_ODOM, t, odom)
        if k == BAG_STEPS:
            break  # the final state has no step after it
        eta_ref = (8.0, -4.0, 0.4) if t >= 0.5 else (0.0, 0.0, 0.0)
        write(
            names.TOPIC_CONTROLLER_STATUS,
            t,
            message(
                store,
                "dp_interfaces/msg/ControllerStatus",
                header=_header(store, t),
                step=k,
                eta_ref=eta_ref,
                eta_d=(n + 0.5, e, psi),
            ),
        )
        failed = t >= 1.0
        force = [2.0 * k, -1.0 * k] if not failed else [2.0 * k, 0.0]
        write(
            names.TOPIC_ALLOCATION,
            t,
            message(
                store,
                "dp_interfaces/msg/AllocationStatus",
                header=_header(store, t),
                step=k,
                names=BAG_NAMES,
                method="scaled",
                alpha=1.0 - 0.01 * k,
                tau_uc=_wrench(store, 100.0, 0.0, 5.0),
                tau_d=_wrench(store, (1.0 - 0.01 * k) * 100.0, 0.0, (1.0 - 0.01 * k) * 5.0),
                force=force,
                healthy=[True, not failed],
                effectiveness=[1.0, 0.0 if failed else 1.0],
                saturated=k > 20,
                min_singular_value=math.nan,
            ),
        )
        write(
            names.TOPIC_SIM_FORCE,
            t,
            message(store, "dp_interfaces/msg/ThrusterCommand", header=_header(store, t), names=BAG_NAMES, force=force),
        )
    for t, healthy in ((0.0, [True, True]), (1.0, [True, False])):
        write(
            names.TOPIC_SIM_HEALTH,
            t,
            message(
                store,
                "dp_interfaces/msg/ThrusterHealth",
                header=_header(store, t),
                names=BAG_NAMES,
                healthy=healthy,
                effectiveness=[1.0 if h else 0.0 for h in healthy],
                fully_actuated=all(healthy),
            ),
        )
    for t, statuses in (
        (0.3, [("sim: clock", 1, "late")]),
        (0.5, [("allocator: thruster stern", 2, "failed"), ("sim: clock", 1, "late")]),
        (0.6, [("allocator: thruster stern", 2, "failed"), ("sim: clock", 0, "")]),
        (1.5, [("allocator: thruster stern", 0, "ok")]),
    ):
        array = message(
            store,
            "diagnostic_msgs/msg/DiagnosticArray",
            header=_header(store, t, ""),
            status=[
                message(store, "diagnostic_msgs/msg/DiagnosticStatus", level=level, name=name, message=text)
                for name, level, text in statuses
            ],
        )
        write(names.TOPIC_DIAGNOSTICS, t, array)
    writer.close()
    return path
