"""What the console's web side talks to: a :class:`Backend` (a live graph or a bag) and its :class:`Outcome`.

The web app (:mod:`dp_console.app`) never sees ROS: it reads ``state()`` (a JSON-able
snapshot in the schema below) whenever ``version()`` has moved, and sends the operator's
commands through ``goto``, ``hold`` and ``set_in_service``, whose :class:`Outcome` is the
graph's own answer (a refusal by the graph is an answer too, with its reason). A backend is
fed from other threads (rclpy's executor, a playback clock), so ``state()`` and ``version()``
are thread-safe. Two implement it: :class:`dp_console.bag.BagBackend` (mode ``"bag"``, which
refuses every command to the vessel) and ``dp_console.live.LiveBackend`` (mode ``"live"``).

The state schema (SI units and degrees at this edge, since it is what the page shows; ``null``
when unknown)::

    mode, namespace, t (s, the odometry stamp), stamp_wall_ms (epoch ms of that stamp, live; else null)
    vessel: {name, outline: [[x fwd, y stbd], ...] (body, m), length_m}
    pose: {n, e, heading_deg, u, v, r_deg_s} | null;  setpoint, reference: {n, e, heading_deg} | null
    trail: [[t, n, e], ...]
    environment: {current: {speed_mps, toward_deg} | null, wind: {speed_mps, from_deg} | null}
    thrusters: [{name, demand_n, output_n, lower_n, upper_n, angle_deg, azimuth, healthy, in_service,
                 effectiveness, utilisation}]
    allocation: {alpha, method, tau_uc: [X, Y, N], tau_d: [X, Y, N], saturated} | null
    detector: {states: {name: ok|suspect|confirmed}, detections} | null
    alarms: [{id, time, level, name, message, active, acknowledged}]   (AlarmStore.list())
    goal: {status, distance_m, heading_error_deg, elapsed_s, reason, target: {n, e, heading_deg}} | null
    playback: {t0, t1, t, playing}   (bag only)

The helpers below build the parts of that schema from SI values (radians inside), so that
every backend spells them alike.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dp_core.geometry import hull_outline

#: The answer of a bag to a command for the vessel (the app answers 409 for it).
BAG_REFUSAL = "a bag cannot be commanded"


@dataclass(frozen=True)
class Outcome:
    """The answer to a command: accepted (``ok``) or refused, and why, in words for the operator."""

    ok: bool
    reason: str

    def json(self) -> dict:
        return {"ok": self.ok, "reason": self.reason}


class PlaybackError(RuntimeError):
    """Playback (span, seek, play, pause) asked of a backend that has none: a live graph."""


class Backend(abc.ABC):
    """The console's view of a vessel: the latest state, and the commands an operator may give.

    ``alarms`` is the :class:`~dp_console.alarms.AlarmStore` the backend feeds from
    ``diagnostics``; the app acknowledges alarms there and lists them in the state.
    """

    #: "live" or "bag".
    mode: str = "live"
    #: The backend's dp_console.alarms.AlarmStore (not imported here: the store answers with Outcome).
    alarms: Any

    @abc.abstractmethod
    def thruster_names(self) -> list[str]:
        """The thrusters, in configuration order."""

    @abc.abstractmethod
    def state(self) -> dict:
        """The latest snapshot (the module's schema), JSON-able. Thread-safe."""

    @abc.abstractmethod
    def version(self) -> int:
        """A number that grows each time the state changes. Thread-safe."""

    @abc.abstractmethod
    async def goto(self, n: float, e: float, psi: float) -> Outcome:
        """Move to ``(n, e)`` [m] with heading ``psi`` [rad]: the graph's acceptance or refusal."""

    @abc.abstractmethod
    async def hold(self) -> Outcome:
        """Hold position here: the set-point becomes the current pose."""

    @abc.abstractmethod
    async def set_in_service(self, name: str, in_service: bool) -> Outcome:
        """Take thruster ``name`` out of service, or return it, through the fault manager."""

    @abc.abstractmethod
    def current_pose(self) -> tuple[float, float, float] | None:
        """``(n, e, psi)`` [m, m, rad], or None before the first odometry."""

    def span(self) -> tuple[float, float]:
        """``(t0, t1)`` [s]: the recorded time a bag covers."""
        raise PlaybackError(f"a {self.mode} backend has no playback")

    def seek(self, t: float) -> None:
        """Show the state at time ``t`` [s] (clamped into the span)."""
        raise PlaybackError(f"a {self.mode} backend has no playback")

    def play(self, rate: float = 1.0) -> None:
        """Play from the current time at ``rate`` times real time."""
        raise PlaybackError(f"a {self.mode} backend has no playback")

    def pause(self) -> None:
        raise PlaybackError(f"a {self.mode} backend has no playback")

    def close(self) -> None:  # noqa: B027 - optional: a backend with nothing to release keeps this
        """Release what the backend holds (ROS node, threads, files)."""


# ---------------------------------------------------------------- the schema's parts, from SI values


def finite_or_none(value) -> float | None:
    """A float for JSON: None for NaN, infinity or None (JSON has no NaN)."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def heading_deg(psi: float) -> float:
    """A heading [rad] as the page shows it: degrees in (-180, 180]."""
    deg = math.degrees(math.atan2(math.sin(psi), math.cos(psi)))
    return 180.0 if deg == -180.0 else deg


def eta_entry(eta) -> dict | None:
    """``{n, e, heading_deg}`` of a pose ``(n, e, psi)``; None when it is absent or not finite."""
    if eta is None or not all(math.isfinite(float(x)) for x in eta):
        return None
    return {"n": float(eta[0]), "e": float(eta[1]), "heading_deg": heading_deg(float(eta[2]))}


def pose_entry(eta, nu) -> dict | None:
    """``{n, e, heading_deg, u, v, r_deg_s}`` from ``eta`` (n, e, psi) and ``nu`` (u, v, r) in SI."""
    out = eta_entry(eta)
    if out is None:
        return None
    out["u"] = finite_or_none(nu[0])
    out["v"] = finite_or_none(nu[1])
    out["r_deg_s"] = finite_or_none(math.degrees(float(nu[2])))
    return out


def vessel_entry(name: str, positions) -> dict:
    """The drawn vessel: a hull outline enclosing the thruster ``positions`` (body x, y [m])."""
    outline = hull_outline(positions)
    return {
        "name": name,
        "outline": [[float(x), float(y)] for x, y in outline],
        "length_m": float(np.max(outline[:, 0]) - np.min(outline[:, 0])),
    }


def environment_entry(current=None, wind=None) -> dict:
    """``current``: dp_core.vehicle.Current (toward, rad); ``wind``: dp_core.vehicle.Wind (from, rad); or None."""
    return {
        "current": None
        if current is None
        else {"speed_mps": float(current.speed), "toward_deg": math.degrees(current.direction) % 360.0},
        "wind": None
        if wind is None
        else {"speed_mps": float(wind.speed), "from_deg": math.degrees(wind.direction) % 360.0},
    }


def utilisation(demand: float, lower: float, upper: float) -> float | None:
    """``|demand| / limit``, the limit on the demand's side (``upper`` for a push, ``|lower|`` for a pull)."""
    if not math.isfinite(demand):
        return None
    limit = upper if demand >= 0.0 else -lower
    if not math.isfinite(limit) or limit <= 0.0:
        return None
    return abs(demand) / limit


def thruster_entry(
    name: str,
    *,
    demand: float,
    output: float,
    lower: float,
    upper: float,
    angle: float | None,
    azimuth: bool,
    healthy: bool,
    in_service: bool,
    effectiveness: float,
) -> dict:
    """One thruster of the state: forces [N], ``angle`` [rad] (shown for azimuths only)."""
    return {
        "name": name,
        "demand_n": finite_or_none(demand),
        "output_n": finite_or_none(output),
        "lower_n": finite_or_none(lower),
        "upper_n": finite_or_none(upper),
        "angle_deg": None if not azimuth or angle is None else finite_or_none(math.degrees(angle)),
        "azimuth": bool(azimuth),
        "healthy": bool(healthy),
        "in_service": bool(in_service),
        "effectiveness": finite_or_none(effectiveness),
        "utilisation": utilisation(float(demand), float(lower), float(upper)),
    }
