"""The console on a recorded run: :class:`BagBackend` replays a bag of this project as states.

The bag is read once, with the project's reader (:func:`dp_analysis.analysis.iter_messages`:
no ROS, any namespace), into arrays per topic; the state at a time is then put together from
the latest message of each topic at or before it, which is what a live console would have
shown then. The timeline is the odometry (``dp/sim/odom``): the shown ``t`` is always the stamp
of an odometry message, and the pose is that message's. Beside it: the set-point and the
smoothed reference (``dp/controller/status``), the allocation (``dp/allocation``: alpha,
method, tau_uc and tau_d, each thruster's demand, in-service mask and effectiveness), the
forces that acted (``dp/sim/thruster_force``), the physical failures
(``dp/sim/thruster_failure``), the detector (``dp/fault_detector/status``, when the run had
one) and the alarms (``diagnostics``, timed by :func:`dp_analysis.analysis.diagnostic_events`).

The playback clock is computed, not ticked: while playing, the time shown is
``t_start + rate * (clock() - wall_start)``, so no task has to run and a test can drive it with
a clock of its own. The alarms are replayed into the :class:`AlarmStore` up to the time shown;
a seek back replays them from the start (acknowledgements made meanwhile are kept).

The vessel's outline encloses the thruster positions the bag's run description records
(``dp-run`` stores them); the azimuths, the vessel's name and the wind come from the scenario
file the description names, when it can still be read. A bag commands nothing: every command
to the vessel is refused with :data:`dp_console.backend.BAG_REFUSAL` (the app answers 409).
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import numpy as np

from dp_analysis.analysis import bag_namespace, custom_data, diagnostic_events, iter_messages
from dp_analysis.bag import BagError, check_bag
from dp_console.alarms import LEVEL_NAMES, AlarmStore
from dp_console.backend import (
    BAG_REFUSAL,
    Backend,
    Outcome,
    environment_entry,
    eta_entry,
    finite_or_none,
    pose_entry,
    thruster_entry,
    vessel_entry,
)
from dp_core.vehicle import Current
from dp_graph import names

ODOM = names.resolve(names.TOPIC_SIM_ODOM)
STATUS = names.resolve(names.TOPIC_CONTROLLER_STATUS)
ALLOCATION = names.resolve(names.TOPIC_ALLOCATION)
FORCE = names.resolve(names.TOPIC_SIM_FORCE)
FAILURE = names.resolve(names.TOPIC_SIM_HEALTH)
HEALTH = names.resolve(names.TOPIC_HEALTH)
DETECTOR = names.resolve(names.TOPIC_FDI_STATUS)
TOPICS = (ODOM, STATUS, ALLOCATION, FORCE, FAILURE, HEALTH, DETECTOR)
#: The trail is thinned to at most this many points (the page draws a polyline of them).
MAX_TRAIL_POINTS = 600
#: Stamps are whole nanoseconds, read back as ``sec + nanosec * 1e-9``: a time within this of a stamp is
#: at that stamp (0.3 s is stored as 0.30000000000000004).
STAMP_TOLERANCE_S = 1e-9
_LEVELS = {name: level for level, name in LEVEL_NAMES.items()}


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _wrench(w) -> tuple[float, float, float]:
    return (w.force.x, w.force.y, w.torque.z)


def _latest(stamps: np.ndarray, t: float) -> int:
    """The index of the last stamp at or before ``t``; -1 when there is none."""
    return int(np.searchsorted(stamps, t + STAMP_TOLERANCE_S, side="right")) - 1


def _scenario(info: dict):
    """The run's scenario, loaded from the file its description names (as recorded, or in this checkout); else None."""
    from dp_core.config import load_scenario

    source = info.get("source")
    if not source:
        return None
    for path in (Path(source), Path(__file__).resolve().parents[2] / source):
        if path.is_file():
            try:
                return load_scenario(path)
            except Exception:  # noqa: BLE001 - a file changed since the run just means less to show
                return None
    return None


class _Series:
    """One topic's messages in stamp order: ``t`` (s) and the rows ``get`` gives of each."""

    def __init__(self, messages: list, get):
        messages = sorted(messages, key=_stamp)
        self.t = np.array([_stamp(m) for m in messages], dtype=float)
        self.rows = [get(m) for m in messages]

    def at(self, t: float):
        i = _latest(self.t, t)
        return self.rows[i] if i >= 0 else None


class _ReplayedAlarms(AlarmStore):
    """The alarms of a replay: the operator's acknowledgements are remembered, to apply again after a seek back."""

    def __init__(self):
        super().__init__()
        self.acknowledged_ids: set[int] = set()

    def acknowledge(self, alarm_id) -> Outcome:
        outcome = super().acknowledge(alarm_id)
        if outcome.ok:
            self.acknowledged_ids.add(alarm_id)
        return outcome

    def reacknowledge(self) -> None:
        """Acknowledge again what the operator acknowledged (ids are the same in every replay from the start)."""
        for alarm_id in self.acknowledged_ids:
            super().acknowledge(alarm_id)


def _per_thruster(msg, names_, field: str, default) -> list:
    """A per-thruster field of ``msg`` in the order of ``names_`` (a message may name them in its own order)."""
    given = getattr(msg, field, None)
    values = dict(zip(msg.names, given.tolist() if hasattr(given, "tolist") else list(given or ())))
    return [values.get(name, default) for name in names_]


def _vessel(info: dict, thrusters: list[str]) -> tuple[list[float], list[float], list[bool], dict, dict]:
    """The thrusters' limits and kinds, the vessel drawn and the environment: from the run description
    (``dp-run`` records limits, positions and current), the rest from its scenario file when it can be read."""
    scenario = _scenario(info)
    vehicle = scenario.vehicle if scenario is not None else None
    by_name = {t.name: t for t in vehicle.thrusters.thrusters} if vehicle is not None else {}
    lower = info.get("lower") or [by_name[k].lower if k in by_name else -math.inf for k in thrusters]
    upper = info.get("upper") or [by_name[k].upper if k in by_name else math.inf for k in thrusters]
    azimuth = [bool(by_name[k].azimuth) if k in by_name else False for k in thrusters]
    positions = info.get("positions") or [by_name[k].position if k in by_name else (0.0, 0.0) for k in thrusters]
    name = Path(vehicle.source).stem if vehicle is not None and vehicle.source else str(info.get("scenario", "vessel"))
    current = None
    if "current" in info:
        current = Current(float(info["current"]["speed"]), math.radians(float(info["current"]["direction_deg"])))
    elif scenario is not None:
        current = scenario.current
    environment = environment_entry(current, scenario.wind if scenario is not None else None)
    return [float(x) for x in lower], [float(x) for x in upper], azimuth, vessel_entry(name, positions), environment


class BagBackend(Backend):
    """A recorded run as states on a playback clock: ``seek``, ``play``, ``pause`` (mode ``"bag"``)."""

    mode = "bag"

    def __init__(self, path: Path | str, *, trail_s: float = 300.0, clock=time.monotonic):
        self.path = Path(path)
        self.trail_s = float(trail_s)
        self._clock = clock
        self.alarms = _ReplayedAlarms()
        check_bag(self.path)  # BagError naming what is missing, before anything is read
        info = custom_data(self.path)
        self.namespace = bag_namespace(self.path)
        messages: dict[str, list] = {topic: [] for topic in TOPICS}
        for topic, _log_time, msg in iter_messages(self.path, set(TOPICS)):
            messages[topic].append(msg)
        odom = sorted(messages[ODOM], key=_stamp)
        if not odom:
            raise BagError(f"{self.path}: no odometry ({ODOM}) in the bag: there is nothing to replay")
        self._t = np.array([_stamp(m) for m in odom])
        self._eta = np.array(
            [(m.pose.pose.position.x, m.pose.pose.position.y, _yaw(m.pose.pose.orientation)) for m in odom]
        )
        self._nu = np.array([(m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.angular.z) for m in odom])
        alloc, force = messages[ALLOCATION], messages[FORCE]
        if alloc:
            self._names = list(alloc[0].names)
        elif force:
            self._names = list(force[0].names)
        else:
            self._names = list(info.get("names", ()))
        self._lower, self._upper, self._azimuth, self._vessel, self._environment = _vessel(info, self._names)

        self._status = _Series(messages[STATUS], lambda m: (tuple(m.eta_ref), tuple(getattr(m, "eta_d", m.eta_ref))))
        self._alloc = _Series(
            alloc,
            lambda m: {
                "alpha": float(m.alpha),
                "method": getattr(m, "method", "") or info.get("allocation", "scaled"),
                "tau_uc": _wrench(m.tau_uc),
                "tau_d": _wrench(m.tau_d),
                "saturated": bool(getattr(m, "saturated", False)),
                "force": _per_thruster(m, self._names, "force", math.nan),
                "healthy": _per_thruster(m, self._names, "healthy", True),
                "effectiveness": _per_thruster(m, self._names, "effectiveness", 1.0),
                "angle": _per_thruster(m, self._names, "angle", None),
            },
        )
        self._force = _Series(
            force,
            lambda m: (_per_thruster(m, self._names, "force", math.nan), _per_thruster(m, self._names, "angle", None)),
        )
        self._failure = _Series(messages[FAILURE], lambda m: _per_thruster(m, self._names, "healthy", True))
        self._health = _Series(
            messages[HEALTH],
            lambda m: (
                _per_thruster(m, self._names, "healthy", True),
                _per_thruster(m, self._names, "effectiveness", 1.0),
            ),
        )
        self._detector = _Series(
            messages[DETECTOR],
            lambda m: {"states": dict(zip(m.names, m.state)), "detections": int(m.detections)},
        )

        # diagnostic_events times them in run time: sim time in lock-step, as the stamps; in real time the
        # seconds since the first state, taken back here to stamps (wall-clock), the timeline's time.
        offset = float(self._t[0]) if info.get("mode") == "realtime" else 0.0
        self._events = [
            (e.t + offset, _LEVELS.get(e.level, 0), e.name, e.message) for e in diagnostic_events(self.path)
        ]
        self._event_t = np.array([e[0] for e in self._events], dtype=float)
        self._fed = 0

        self._lock = threading.RLock()
        self._t0, self._t1 = float(self._t[0]), float(self._t[-1])
        self._shown = self._t0  # the playback time while paused; the start time while playing
        self._playing = False
        self._rate = 1.0
        self._wall_start = 0.0
        self._moves = 0  # seeks, plays and pauses: each changes the state shown
        self._seen: tuple | None = None
        self._version = 0

    # ------------------------------------------------------------ the Backend interface

    def thruster_names(self) -> list[str]:
        return list(self._names)

    def span(self) -> tuple[float, float]:
        return self._t0, self._t1

    def seek(self, t: float) -> None:
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"seek: t must be finite, got {t}")
        with self._lock:
            self._shown = min(self._t1, max(self._t0, t))
            self._wall_start = self._clock()
            self._moves += 1

    def play(self, rate: float = 1.0) -> None:
        rate = float(rate)
        if not (math.isfinite(rate) and rate > 0.0):
            raise ValueError(f"play: rate must be positive, got {rate}")
        with self._lock:
            t = self._now()
            self._shown = self._t0 if t >= self._t1 else t  # at the end, play starts again
            self._wall_start = self._clock()
            self._rate = rate
            self._playing = True
            self._moves += 1

    def pause(self) -> None:
        with self._lock:
            self._shown = self._now()
            self._playing = False
            self._moves += 1

    def version(self) -> int:
        with self._lock:
            i = self._index(self._now())
            key = (i, self._playing, self._moves, self.alarms.version)
            if key != self._seen:
                self._seen = key
                self._version += 1
            return self._version

    def state(self) -> dict:
        with self._lock:
            t = self._now()
            state = self._state_at(self._index(t))
            state["playback"] = {"t0": self._t0, "t1": self._t1, "t": t, "playing": self._playing, "rate": self._rate}
            state["alarms"] = self.alarms.list()
            return state

    def current_pose(self) -> tuple[float, float, float] | None:
        with self._lock:
            i = self._index(self._now())
            return tuple(float(x) for x in self._eta[i])

    async def goto(self, n: float, e: float, psi: float) -> Outcome:
        return Outcome(False, BAG_REFUSAL)

    async def hold(self) -> Outcome:
        return Outcome(False, BAG_REFUSAL)

    async def set_in_service(self, name: str, in_service: bool) -> Outcome:
        return Outcome(False, BAG_REFUSAL)

    # ------------------------------------------------------------ under the lock

    def _now(self) -> float:
        """The playback time; playing past the end stops there."""
        if not self._playing:
            return self._shown
        t = self._shown + self._rate * (self._clock() - self._wall_start)
        if t >= self._t1:
            self._shown, self._playing = self._t1, False
            self._moves += 1
            return self._t1
        return t

    def _index(self, t: float) -> int:
        """The odometry shown at ``t`` (the last at or before it), with the alarms brought up to ``t``."""
        self._replay_alarms(t)
        return max(0, _latest(self._t, t))

    def _replay_alarms(self, t: float) -> None:
        upto = _latest(self._event_t, t) + 1
        if upto < self._fed:
            self.alarms.reset()
            self._fed = 0
            self._feed(upto)
            self.alarms.reacknowledge()
        else:
            self._feed(upto)

    def _feed(self, upto: int) -> None:
        for t, level, name, message in self._events[self._fed : upto]:
            self.alarms.update(name, level, message, t)
        self._fed = max(self._fed, upto)

    def _state_at(self, i: int) -> dict:
        t = float(self._t[i])
        status = self._status.at(t)
        alloc = self._alloc.at(t)
        force = self._force.at(t)
        failure = self._failure.at(t)
        health = self._health.at(t)
        n = len(self._names)
        ones, trues = [1.0] * n, [True] * n
        physical = failure if failure is not None else trues
        if alloc is not None:
            in_service, effectiveness = alloc["healthy"], alloc["effectiveness"]
        elif health is not None:
            in_service, effectiveness = health
        else:
            in_service, effectiveness = trues, ones
        demand = alloc["force"] if alloc is not None else [math.nan] * n
        output, acting = force if force is not None else ([math.nan] * n, [None] * n)
        thrusters = []
        for k, name in enumerate(self._names):
            angle = acting[k] if acting[k] is not None else (alloc["angle"][k] if alloc is not None else None)
            thrusters.append(
                thruster_entry(
                    name,
                    demand=demand[k],
                    output=output[k],
                    lower=self._lower[k],
                    upper=self._upper[k],
                    angle=angle,
                    azimuth=self._azimuth[k],
                    healthy=physical[k],
                    in_service=in_service[k],
                    effectiveness=effectiveness[k],
                )
            )
        j0 = int(np.searchsorted(self._t, t - self.trail_s, side="left"))
        step = max(1, math.ceil((i + 1 - j0) / MAX_TRAIL_POINTS))
        trail_idx = list(range(j0, i + 1, step))
        if trail_idx[-1] != i:
            trail_idx.append(i)
        return {
            "mode": self.mode,
            "namespace": self.namespace,
            "t": t,
            "stamp_wall_ms": None,
            "vessel": self._vessel,
            "pose": pose_entry(self._eta[i], self._nu[i]),
            "setpoint": eta_entry(status[0]) if status is not None else None,
            "reference": eta_entry(status[1]) if status is not None else None,
            "trail": [[float(self._t[j]), float(self._eta[j, 0]), float(self._eta[j, 1])] for j in trail_idx],
            "environment": self._environment,
            "thrusters": thrusters,
            "allocation": None
            if alloc is None
            else {
                "alpha": finite_or_none(alloc["alpha"]),
                "method": alloc["method"],
                "tau_uc": [finite_or_none(x) for x in alloc["tau_uc"]],
                "tau_d": [finite_or_none(x) for x in alloc["tau_d"]],
                "saturated": alloc["saturated"],
            },
            "detector": self._detector.at(t),
            "goal": None,
        }
