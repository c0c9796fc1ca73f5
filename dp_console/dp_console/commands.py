"""Checking an operator's command before anything is sent: pure functions, no I/O.

A command arrives as JSON from the page (or from anyone who has the token). Each parser takes
the decoded body and gives either the command (SI units, radians) or an :class:`Outcome`
refusal that names the field and the reason; the app answers 400 for those. The checks
against the vessel's situation (:func:`check_move`: the distance from the current pose against
``--max-move``; :func:`check_geofence`: inside the scenario's geofence) give the refusals the
app answers 422 for. The graph checks again (the motion controller refuses a set-point outside
its geofence, whatever its source); the console refuses first, so that an operator's slip never
leaves the console.

Numbers must be JSON numbers (not strings, not booleans), finite, and within
:data:`MAX_COORDINATE_M` (n, e) or :data:`MAX_HEADING_DEG` (heading): further than that is a typo,
not a place. Unknown fields are refused too, since a misspelt field would otherwise be ignored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dp_console.backend import Outcome

#: The largest |n| or |e| [m] a set-point may have: 100 km from the origin of the NED frame.
MAX_COORDINATE_M = 1e5
#: The heading of a set-point may be given in [-360, 360] degrees.
MAX_HEADING_DEG = 360.0
#: The fastest playback rate (times real time).
MAX_PLAYBACK_RATE = 64.0
#: Playback operations.
PLAYBACK_OPS = ("play", "pause", "seek")


@dataclass(frozen=True)
class SetpointCommand:
    """A set-point: ``n``, ``e`` [m], ``psi`` [rad] (NED)."""

    n: float
    e: float
    psi: float


@dataclass(frozen=True)
class ThrusterCommand:
    name: str
    in_service: bool


@dataclass(frozen=True)
class PlaybackCommand:
    """``op`` play (at ``rate``), pause, or seek (to ``t`` [s])."""

    op: str
    t: float | None = None
    rate: float = 1.0


def _refuse(field: str, reason: str) -> Outcome:
    return Outcome(False, f"{field}: {reason}")


def _object(data, fields: tuple[str, ...], required: tuple[str, ...]) -> Outcome | None:
    """A refusal unless ``data`` is a JSON object with every ``required`` field and no field beyond ``fields``."""
    if not isinstance(data, dict):
        return Outcome(False, f"the body must be a JSON object, got {type(data).__name__}")
    unknown = sorted(str(k) for k in data if k not in fields)
    if unknown:
        listed = ", ".join(unknown)[:200]
        return Outcome(False, f"unknown field(s) {listed} (expected {', '.join(fields) or 'none'})")
    for name in required:
        if name not in data:
            return _refuse(name, "missing")
    return None


def _number(data: dict, field: str, limit: float, unit: str) -> float | Outcome:
    """``data[field]`` as a finite float with ``|value| <= limit``, or the refusal naming the field."""
    value = data[field]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return _refuse(field, f"must be a number, got {type(value).__name__} {value!r}"[:200])
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        return _refuse(field, f"must be finite, got {value!r}"[:200])
    if abs(x) > limit:
        return _refuse(field, f"{x:g} {unit} is out of range [-{limit:g}, {limit:g}] {unit}")
    return x


def parse_setpoint(data) -> SetpointCommand | Outcome:
    """``{"n": m, "e": m, "heading_deg": deg}`` as a :class:`SetpointCommand` (heading in rad), or the refusal."""
    fields = ("n", "e", "heading_deg")
    refusal = _object(data, fields, fields)
    if refusal is not None:
        return refusal
    values = []
    for field, limit, unit in (
        ("n", MAX_COORDINATE_M, "m"),
        ("e", MAX_COORDINATE_M, "m"),
        ("heading_deg", MAX_HEADING_DEG, "deg"),
    ):
        value = _number(data, field, limit, unit)
        if isinstance(value, Outcome):
            return value
        values.append(value)
    n, e, heading = values
    return SetpointCommand(n, e, math.radians(heading))


def check_move(target: SetpointCommand, pose: tuple[float, float, float] | None, max_move: float) -> Outcome:
    """Refused when ``target`` lies more than ``max_move`` m from ``pose`` (n, e, psi), or no pose is known."""
    if pose is None or not all(math.isfinite(float(x)) for x in pose[:2]):
        return Outcome(False, "n, e: no current pose known yet, so the distance of the move cannot be checked")
    distance = math.hypot(target.n - pose[0], target.e - pose[1])
    if distance > max_move:
        return Outcome(
            False,
            f"n, e: the set-point is {distance:.1f} m from the current pose, beyond the console's max move of "
            f"{max_move:g} m (--max-move)",
        )
    return Outcome(True, f"{distance:.1f} m from the current pose")


def check_geofence(target: SetpointCommand, geofence) -> Outcome:
    """Refused when ``geofence`` (anything with ``reason_outside(n, e) -> str | None``) says it lies outside."""
    if geofence is None:
        return Outcome(True, "no geofence")
    reason = geofence.reason_outside(target.n, target.e)
    if reason is not None:
        return Outcome(False, f"n, e: {reason}")
    return Outcome(True, "inside the geofence")


def parse_hold(data) -> Outcome | None:
    """``{}`` (or an empty body, None): no refusal. Any field is refused."""
    if data is None:
        return None
    return _object(data, (), ())


def parse_thruster(data, names) -> ThrusterCommand | Outcome:
    """``{"name": NAME, "in_service": bool}`` with NAME one of ``names``, or the refusal."""
    fields = ("name", "in_service")
    refusal = _object(data, fields, fields)
    if refusal is not None:
        return refusal
    name, in_service = data["name"], data["in_service"]
    if not isinstance(name, str):
        return _refuse("name", f"must be a string, got {type(name).__name__}")
    if name not in names:
        return _refuse("name", f"no thruster {name[:64]!r} (thrusters: {', '.join(names)})")
    if not isinstance(in_service, bool):
        return _refuse("in_service", f"must be true or false, got {in_service!r}"[:200])
    return ThrusterCommand(name, in_service)


def parse_ack(data) -> int | Outcome:
    """``{"id": ID}`` with an integer alarm id, or the refusal."""
    refusal = _object(data, ("id",), ("id",))
    if refusal is not None:
        return refusal
    alarm_id = data["id"]
    if isinstance(alarm_id, bool) or not isinstance(alarm_id, int):
        return _refuse("id", f"must be an integer alarm id, got {alarm_id!r}"[:200])
    return alarm_id


def parse_playback(data) -> PlaybackCommand | Outcome:
    """``{"op": "play", "rate"?: x}``, ``{"op": "pause"}`` or ``{"op": "seek", "t": s}``, or the refusal."""
    refusal = _object(data, ("op", "t", "rate"), ("op",))
    if refusal is not None:
        return refusal
    op = data["op"]
    if op not in PLAYBACK_OPS:
        return _refuse("op", f"must be one of {', '.join(PLAYBACK_OPS)}, got {op!r}"[:200])
    if op == "seek":
        if "t" not in data:
            return _refuse("t", "missing (seek needs the time to show, in s)")
        t = _number(data, "t", math.inf, "s")
        return t if isinstance(t, Outcome) else PlaybackCommand("seek", t=t)
    if "t" in data:
        return _refuse("t", f"only with op seek, not {op}")
    if op == "play":
        rate = 1.0
        if "rate" in data:
            rate = _number(data, "rate", MAX_PLAYBACK_RATE, "x")
            if isinstance(rate, Outcome):
                return rate
            if rate <= 0.0:
                return _refuse("rate", f"must be positive, got {rate:g}")
        return PlaybackCommand("play", rate=rate)
    if "rate" in data:
        return _refuse("rate", "only with op play")
    return PlaybackCommand("pause")
