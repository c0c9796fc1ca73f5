"""A set-point goal (``dp/goto``): how far the vessel is from it, and when it is reached.

The motion controller tracks one goal at a time. Each control step gives the
distance to the target and the heading error, and the goal is *reached* once
both stay within their tolerances for ``settle_time`` of the controller's
clock, so that a vessel passing through the target on its way is not taken as
there. Pure bookkeeping: the controller's law is unchanged by a goal; the
goal's target is simply the controller's set-point ``eta_ref``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import ConfigError
from .kinematics import wrap_angle


@dataclass(frozen=True)
class Tolerances:
    """When a goal counts as reached: position [m], heading [rad], and how long both must hold [s]."""

    position: float = 0.5
    heading: float = math.radians(2.0)
    settle_time: float = 2.0

    def __post_init__(self) -> None:
        for name in ("position", "heading"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f"the goal's {name} tolerance must be a positive number, got {value}")
        if not (math.isfinite(self.settle_time) and self.settle_time >= 0.0):
            raise ConfigError(f"the goal's settle time must be >= 0 s, got {self.settle_time}")

    def with_overrides(self, position: float, heading: float, settle_time: float) -> Tolerances:
        """These tolerances with a goal's own values where they are given (> 0)."""
        return Tolerances(
            position if position > 0.0 else self.position,
            heading if heading > 0.0 else self.heading,
            settle_time if settle_time > 0.0 else self.settle_time,
        )


@dataclass(frozen=True)
class Progress:
    """One step of a goal: distance [m], heading error [rad], time since accepted [s], and whether reached."""

    distance: float
    heading_error: float
    elapsed: float
    reached: bool


class GoalTracker:
    """Follows one goal ``target`` = (n, e, psi) from its acceptance at ``t0`` (s of the controller's clock).

    ``t0`` None: accepted before the controller's first step; its time starts at the first :meth:`step`.
    """

    def __init__(self, target: tuple[float, float, float], tolerances: Tolerances, t0: float | None):
        self.target = target
        self.tolerances = tolerances
        self.t0 = t0
        self._within_since: float | None = None

    def errors(self, eta) -> tuple[float, float]:
        """Distance [m] and heading error target - psi wrapped to (-pi, pi] [rad] at the pose ``eta``."""
        distance = math.hypot(self.target[0] - eta[0], self.target[1] - eta[1])
        return distance, wrap_angle(self.target[2] - eta[2])

    def step(self, eta, t: float) -> Progress:
        """The goal's progress at pose ``eta`` and time ``t``; reached once within the tolerances for settle_time."""
        if self.t0 is None:
            self.t0 = t
        distance, heading_error = self.errors(eta)
        within = distance <= self.tolerances.position and abs(heading_error) <= self.tolerances.heading
        if not within:
            self._within_since = None
        elif self._within_since is None:
            self._within_since = t
        reached = self._within_since is not None and t - self._within_since >= self.tolerances.settle_time
        return Progress(distance, heading_error, t - self.t0, reached)
