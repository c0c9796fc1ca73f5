"""Reading a recorded run back as numpy arrays: ``load_run(bag) -> RunData``.

Needs no ROS graph and no ``dp_interfaces`` package: messages are decoded
from the definitions embedded in the bag. Bags of any namespace are read:
recorded names (``/vessel1/dp/sim/odom``) are taken back to the contract's
un-namespaced ones (``/dp/sim/odom``) on reading (:func:`bag_namespace`).

The reader API, for scripts and notebooks (``dp-replay``, its figures and the
paper report use exactly these)::

    from dp_analysis.analysis import load_run, open_bag
    run = load_run("runs/paper/paper-1-nominal-aw/bag")   # dp_core.rundata.RunData
    run.t, run.eta, run.nu          # (N+1,) s; (N+1, 3) n, e [m], psi [rad]; u, v [m/s], r [rad/s]
    run.eta_ref, run.nu_ref         # (N, 3) set-point and nu_ref = P e_p at t_k
    run.tau_uc, run.tau_d, run.alpha  # (N, 3) X, Y [N], N [N m]; (N,) scaling factor
    run.u_cmd, run.u_applied        # (N, n) commanded and applied thruster forces [N]
    run.angle_cmd, run.angle_applied  # (N, n) azimuths: commanded and acting angles [rad]; else None
    from dp_core.metrics import summary; summary(run)  # the metrics of summary.json

    rec = open_bag(bag)             # the same RunData plus message counts, events and the
    rec.run, rec.counts, rec.events, rec.missing   # topics missing (NaN-filled signals)
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from dp_analysis import sea_topics
from dp_analysis.bag import BagError, check_bag
from dp_core.rundata import RunData
from dp_graph import names

#: Topics a full analysis needs, and what each gives.
REQUIRED = {
    "/dp/sim/odom": "positions and velocities",
    "/dp/controller/status": "set-points and velocity references",
    "/dp/allocation": "tau_uc, tau_d, alpha and commanded forces",
    "/dp/sim/thruster_force": "applied forces",
}

#: Read when present (a run at sea, a run navigating by its sensors).
OPTIONAL = sea_topics.OPTIONAL


def custom_data(bag: Path) -> dict:
    """The run description the recorder stores in ``metadata.yaml`` (scenario, rate, limits)."""
    meta = yaml.safe_load((Path(bag) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    raw = (meta.get("custom_data") or {}).get("dp_run")
    return json.loads(raw) if raw else {}


def bag_namespace(bag: Path, topic_names=None) -> str:
    """The namespace a bag was recorded in: the run description's, else where ``dp/sim/odom`` sits."""
    info = custom_data(bag)
    if "namespace" in info:
        return names.namespace_of(info["namespace"])
    if topic_names is None:
        topic_names = message_counts(bag).keys()
    return names.namespace_of_topics(topic_names)


def iter_messages(bag: Path, topics=None, counts: dict | None = None):
    """Yield ``(topic, log_time_ns, msg)`` for every message (or those of ``topics``) in recorded order.

    Topics are named without the bag's namespace (``/dp/sim/odom``, see
    :func:`bag_namespace`), both in ``topics`` and in what is yielded. ``counts``:
    filled with :func:`message_counts`'s answer from the same reading. Raises
    BagError naming what is missing for a path that is not a bag, and
    suggesting ``dp-replay --repair`` for a damaged (truncated) one.
    """
    check_bag(bag)
    try:
        with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.EMPTY)) as reader:
            if counts is not None:
                counts.update(_counts(reader))
            ns = bag_namespace(bag, [c.topic for c in reader.connections])
            name = {c.topic: names.canonical(c.topic, ns) for c in reader.connections}
            wanted = [c for c in reader.connections if topics is None or name[c.topic] in topics]
            if not wanted:
                return
            for connection, log_time, raw in reader.messages(connections=wanted):
                yield name[connection.topic], log_time, reader.deserialize(raw, connection.msgtype)
    except BagError:
        raise
    except Exception as exc:  # rosbags raises several types for a damaged file
        raise BagError(
            f"{bag}: cannot read the bag ({exc}); if the recorder was killed, run dp-replay --repair {bag}"
        ) from None


def message_counts(bag: Path) -> dict[str, int]:
    """``{topic: messages}`` as the bag's index states them (no message is decoded)."""
    check_bag(bag)
    try:
        with AnyReader([Path(bag)], default_typestore=get_typestore(Stores.EMPTY)) as reader:
            return _counts(reader)
    except Exception as exc:  # noqa: BLE001
        raise BagError(
            f"{bag}: cannot read the bag ({exc}); if the recorder was killed, run dp-replay --repair {bag}"
        ) from None


def _counts(reader) -> dict[str, int]:
    """``{topic: messages}`` from an open reader's index (a topic may have several connections)."""
    counts: dict[str, int] = defaultdict(int)
    for c in reader.connections:
        counts[c.topic] += c.msgcount
    return dict(counts)


def read_messages(bag: Path, topics=None) -> tuple[dict[str, list], dict[str, int]]:
    """Decode every message (or those of ``topics``) in recorded order: ``{topic: [msg, ...]}`` and counts.

    Messages are keyed by un-namespaced topic (as :func:`iter_messages`), the
    counts by the names as recorded.
    """
    out = defaultdict(list)
    counts: dict[str, int] = {}
    for topic, _t, msg in iter_messages(bag, topics, counts):
        out[topic].append(msg)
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


def load_run(bag: Path | str, *, allow_missing: bool = False) -> RunData:
    """The run recorded in ``bag`` as a :class:`RunData` of numpy arrays (SI units, radians).

    The entry point for notebooks and scripts (see the module docstring). Raises
    BagError listing the topics that are missing; with ``allow_missing`` the
    signals of missing topics are NaN instead (see :func:`open_bag`).
    """
    return load_run_and_counts(bag, allow_missing=allow_missing)[0]


def load_run_and_counts(bag: Path | str, *, allow_missing: bool = False) -> tuple[RunData, dict[str, int]]:
    """:func:`load_run` and :func:`message_counts` from one reading of the bag."""
    bag = Path(bag)
    messages, counts = read_messages(bag, set(REQUIRED) | set(OPTIONAL))
    missing = missing_topics(messages)
    if missing and not allow_missing:
        raise BagError(missing_message(bag, missing))
    return _build_run(bag, messages, custom_data(bag)), counts


def missing_message(bag: Path, missing) -> str:
    return f"{bag}: missing topics needed for the analysis: " + ", ".join(
        f"{t} ({REQUIRED.get(t, 'needed')})" for t in missing
    )


def _build_run(bag: Path, messages: dict, info: dict) -> RunData:
    """A RunData from decoded messages; signals of absent topics are NaN (``healthy``: all true)."""
    odom = sorted(messages.get("/dp/sim/odom", []), key=_stamp)
    status = _by_step(messages.get("/dp/controller/status", []))
    alloc = _by_step(messages.get("/dp/allocation", []))
    force = sorted(messages.get("/dp/sim/thruster_force", []), key=_stamp)
    lengths = [len(x) for x in (status, alloc, force) if x]
    if odom:
        lengths.append(len(odom) - 1)
    n_steps = max(0, min(lengths)) if lengths else 0
    if alloc:
        names = tuple(alloc[0].names)
    elif force:
        names = tuple(force[0].names)
    else:
        names = tuple(info.get("names", ()))
    n = len(names)
    rate = float(info.get("control_rate", 0.0))
    if not rate and len(odom) > 1:
        rate = 1.0 / (_stamp(odom[1]) - _stamp(odom[0]))
    if not rate:
        raise BagError(f"{bag}: no control rate: neither custom data 'dp_run' nor two odometry messages")
    L = np.array(info.get("lower", [-math.inf] * n), dtype=float)
    U = np.array(info.get("upper", [math.inf] * n), dtype=float)

    def wrench(w):
        return (w.force.x, w.force.y, w.torque.z)

    def rows(items, get, width, dtype=float, fill=math.nan):
        if not items:
            return np.full((n_steps, width), fill, dtype=dtype)
        return np.array([get(m) for m in items[:n_steps]], dtype=dtype).reshape(n_steps, width)

    if odom:
        odom = odom[: n_steps + 1]
        t = np.array([_stamp(m) for m in odom])
        eta = np.array(
            [(m.pose.pose.position.x, m.pose.pose.position.y, _yaw(m.pose.pose.orientation)) for m in odom]
        ).reshape(-1, 3)
        nu = np.array(
            [(m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.angular.z) for m in odom]
        ).reshape(-1, 3)
    else:
        t = np.arange(n_steps + 1) / rate
        eta = np.full((n_steps + 1, 3), math.nan)
        nu = np.full((n_steps + 1, 3), math.nan)
    return RunData(
        scenario=info.get("scenario", bag.name),
        dt=1.0 / rate,
        names=names,
        L=L,
        U=U,
        t=t,
        eta=eta,
        nu=nu,
        eta_ref=rows(status, lambda m: list(m.eta_ref), 3),
        nu_ref=rows(status, lambda m: list(m.nu_ref), 3),
        tau_uc=rows(alloc, lambda m: wrench(m.tau_uc), 3),
        tau_d=rows(alloc, lambda m: wrench(m.tau_d), 3),
        alpha=rows(alloc, lambda m: [m.alpha], 1).reshape(n_steps),
        u_cmd=rows(alloc, lambda m: list(m.force), n),
        u_applied=rows(force, lambda m: list(m.force), n),
        healthy=rows(alloc, lambda m: list(m.healthy), n, dtype=bool, fill=True),
        # Bags from before the allocation strategies carry neither: scaled, no direction error.
        direction_error=rows(alloc, lambda m: [getattr(m, "direction_error", 0.0)], 1).reshape(n_steps),
        method=(getattr(alloc[0], "method", "") if alloc else "") or info.get("allocation", "scaled"),
        # Bags from before the reference model carry the set-point alone: it was what was tracked.
        eta_d=rows(status, lambda m: list(getattr(m, "eta_d", m.eta_ref)), 3),
        eta_d_dot=rows(status, lambda m: list(getattr(m, "eta_d_dot", (0.0, 0.0, 0.0))), 3),
        **_angles(alloc, force, rows, n, n_steps),
        **sea_topics.run_fields(messages, n_steps),
    )


def _angles(alloc, force, rows, n: int, n_steps: int) -> dict:
    """A vessel with azimuths (a finite ``min_singular_value``): the commanded and acting angles, and more."""
    if not alloc or not math.isfinite(getattr(alloc[0], "min_singular_value", math.nan)):
        return {}
    return {
        "angle_cmd": rows(alloc, lambda m: list(m.angle), n),
        "angle_applied": rows(force, lambda m: list(m.angle), n),
        "min_singular_value": rows(alloc, lambda m: [m.min_singular_value], 1).reshape(n_steps),
        "rate_limited": rows(alloc, lambda m: [m.rate_limited], 1, dtype=bool, fill=False).reshape(n_steps),
    }


# ---------------------------------------------------------------- a whole recording

#: Topics that carry events (set-point changes, faults, accommodation), and /clock to time them.
EVENT_TOPICS = ("/dp/controller/setpoint", "/dp/sim/thruster_failure", "/dp/thruster_health", "/clock")


@dataclass(frozen=True)
class Event:
    """Something that happened at sim time ``t`` (s): ``kind`` is 'setpoint', 'fault', 'restore' or 'accommodate'."""

    t: float
    kind: str
    text: str


@dataclass(frozen=True)
class Recording:
    """A bag read whole: the run (NaN where topics are missing), counts, events and the run description."""

    bag: Path
    run: RunData
    info: dict
    counts: dict[str, int]
    missing: tuple[str, ...]
    events: tuple[Event, ...]


def open_bag(bag: Path | str) -> Recording:
    """Read ``bag`` in one pass: :class:`Recording` with the RunData of :func:`load_run`.

    Never raises for missing topics (they are listed in ``missing`` and their
    signals are NaN); raises BagError for a path that is not a readable bag.
    """
    bag = Path(bag)
    messages: dict[str, list] = defaultdict(list)
    log_times: dict[str, list] = defaultdict(list)
    counts: dict[str, int] = {}
    for topic, log_time, msg in iter_messages(bag, set(REQUIRED) | set(EVENT_TOPICS), counts=counts):
        messages[topic].append(msg)
        log_times[topic].append(log_time)
    info = custom_data(bag)
    run = _build_run(bag, messages, info)
    missing = tuple(missing_topics(messages))
    return Recording(bag, run, info, counts, missing, tuple(_events(run, info, messages, log_times, missing)))


def configuration_matrix(info: dict, names=None) -> np.ndarray | None:
    """The thruster configuration matrix B (3 x n) of the run's vehicle.

    dp-run stores it in the bag (custom data 'dp_run' 'B', row-major); older
    bags only name their scenario file, which is read if it still exists.
    None when neither gives a B for ``names``.
    """
    if info.get("B") is not None:
        B = np.asarray(info["B"], dtype=float).reshape(3, -1)
        return B if names is None or B.shape[1] == len(names) else None
    from dp_core.config import load_scenario

    source = info.get("source")
    if not source:
        return None
    candidates = [Path(source)]
    if not Path(source).is_absolute():
        candidates.append(Path(__file__).resolve().parents[2] / source)
    for path in candidates:
        if path.is_file():
            try:
                thrusters = load_scenario(path).vehicle.thrusters
            except Exception:  # noqa: BLE001 - any unreadable file just means no B
                return None
            if names is not None and tuple(thrusters.names) != tuple(names):
                return None
            return np.asarray(thrusters.B, dtype=float)
    return None


def _names_mask(msg, names) -> dict[str, bool]:
    return dict(zip(msg.names, (bool(h) for h in msg.healthy)))


def _events(run: RunData, info: dict, messages: dict, log_times: dict, missing) -> list[Event]:
    """Set-point changes, physical faults and accommodations, in sim time, from the bag (else the run description)."""
    events: list[Event] = []
    deg = 180.0 / math.pi
    # Set-points: the controller's acknowledgements (stamped with the step they apply from).
    if messages.get("/dp/controller/setpoint"):
        for m in messages["/dp/controller/setpoint"]:
            p = m.pose.position
            events.append(
                Event(
                    _stamp(m),
                    "setpoint",
                    f"set-point n={p.x:g} m, e={p.y:g} m, psi={_yaw(m.pose.orientation) * deg:g} deg",
                )
            )
    elif "/dp/controller/status" not in missing and run.steps:
        for k in range(run.steps):
            if k == 0 or np.any(run.eta_ref[k] != run.eta_ref[k - 1]):
                n_, e_, psi = run.eta_ref[k]
                events.append(Event(k * run.dt, "setpoint", f"set-point n={n_:g} m, e={e_:g} m, psi={psi * deg:g} deg"))
    else:
        for sp in info.get("setpoints", []):
            n_, e_, psi = sp["eta"]
            events.append(Event(float(sp["t"]), "setpoint", f"set-point n={n_:g} m, e={e_:g} m, psi={psi * deg:g} deg"))
    # Physical faults: the simulator's thruster state (stamped in sim time), changes against all-working.
    faults_seen = False
    state = {name: True for name in run.names}
    for m in messages.get("/dp/sim/thruster_failure", []):
        for name, ok in _names_mask(m, run.names).items():
            if state.get(name, True) != ok:
                events.append(
                    Event(_stamp(m), "restore" if ok else "fault", f"{name} {'restored' if ok else 'failed'}")
                )
                faults_seen = True
            state[name] = ok
    # Accommodation: the allocator's health mask per step is exact; else the fault manager's messages.
    if "/dp/allocation" not in missing and run.steps:
        previous = np.ones(len(run.names), dtype=bool)
        for k in range(run.steps):
            mask = run.healthy[k]
            for i in np.flatnonzero(mask != previous):
                events.append(
                    Event(k * run.dt, "accommodate", f"{run.names[i]} {'back in' if mask[i] else 'out of'} allocation")
                )
            previous = mask
    elif messages.get("/dp/thruster_health"):
        clock_log = np.array(log_times.get("/clock", []), dtype=float)
        clock_t = np.array([m.clock.sec + m.clock.nanosec * 1e-9 for m in messages.get("/clock", [])])
        state = {name: True for name in run.names}
        for m, log_time in zip(messages["/dp/thruster_health"], log_times["/dp/thruster_health"]):
            t = _stamp(m)
            if t > float(info.get("duration", math.inf)) + 1.0:  # stamped with wall time: time it by /clock
                if not len(clock_log):
                    continue
                t = float(clock_t[max(0, int(np.searchsorted(clock_log, log_time, "right")) - 1)])
            for name, ok in _names_mask(m, run.names).items():
                if state.get(name, True) != ok:
                    events.append(Event(t, "accommodate", f"{name} {'back in' if ok else 'out of'} allocation"))
                state[name] = ok
    if not faults_seen:
        for f in info.get("faults", []):
            failed = f.get("failed", True)
            events.append(
                Event(
                    float(f["t"]),
                    "fault" if failed else "restore",
                    f"{f['thruster']} {'failed' if failed else 'restored'}",
                )
            )
    return sorted(events, key=lambda e: (e.t, e.kind))


# ---------------------------------------------------------------- diagnostics

LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}


@dataclass(frozen=True)
class DiagnosticEvent:
    """A status changing level to non-OK (or between non-OK levels), or returning to OK, at run time ``t`` (s)."""

    t: float
    level: str
    name: str
    message: str


def _run_time(stamp: float, log_time: int, t0: float | None, duration: float, clock_log, clock_t) -> float:
    """A diagnostics stamp in the run's time: sim time as is; a wall-clock stamp through /clock, else from t0."""
    if stamp <= duration + 1.0:
        return stamp
    if len(clock_log):
        return float(clock_t[max(0, int(np.searchsorted(clock_log, log_time, "right")) - 1)])
    return stamp - t0 if t0 is not None else stamp


def diagnostic_events(bag: Path | str) -> list[DiagnosticEvent]:
    """The non-OK diagnostics of a bag, with their times: each change of a status's level away from
    OK (with its message then), and its return to OK. Times are the run's (sim time in lock-step; from the first
    state in real time)."""
    bag = Path(bag)
    info = custom_data(bag)
    duration = float(info.get("duration", math.inf))
    t0 = None
    clock_log, clock_t = [], []
    diags = []
    for topic, log_time, msg in iter_messages(
        bag, {names.resolve(names.TOPIC_DIAGNOSTICS), names.CLOCK, names.resolve(names.TOPIC_SIM_ODOM)}
    ):
        if topic == names.CLOCK:
            clock_log.append(log_time)
            clock_t.append(msg.clock.sec + msg.clock.nanosec * 1e-9)
        elif topic == names.resolve(names.TOPIC_SIM_ODOM):
            t0 = _stamp(msg) if t0 is None else t0
        else:
            diags.append((log_time, msg))
    if info.get("mode") == "realtime":
        duration = -math.inf  # every stamp is wall-clock time
    clock_log_a, clock_t_a = np.array(clock_log, dtype=float), np.array(clock_t)
    last: dict[str, int] = {}
    events: list[DiagnosticEvent] = []
    for log_time, msg in sorted(diags, key=lambda d: d[0]):
        t = _run_time(_stamp(msg), log_time, t0, duration, clock_log_a, clock_t_a)
        for status in msg.status:
            level = int(status.level)
            if level != last.get(status.name, 0):
                events.append(DiagnosticEvent(t, LEVELS.get(level, str(level)), status.name, status.message))
            last[status.name] = level
    return sorted(events, key=lambda e: (e.t, e.name))
