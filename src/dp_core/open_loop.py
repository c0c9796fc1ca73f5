"""Open-loop force schedules: the motion controller's identification mode.

In open loop the controller's position and velocity loops are bypassed: the
demand ``tau_uc`` follows a piecewise-constant schedule of generalised forces
``(X, Y, N)`` (N, N, N m), each from the first control step at or after its
time. The allocator still scales (alpha) and allocates it, and the simulator
clips it to the thruster limits, so the forces that act are recorded exactly
as in any run. ``dp-identify`` drives the vehicle this way.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from .errors import ConfigError
from .timing import step_at  # the one step rule of the scenario and the nodes


@dataclass(frozen=True)
class ForceStep:
    """The demand ``tau = (X, Y, N)`` (N, N, N m) from time ``t`` (s) on."""

    t: float
    tau: tuple[float, float, float]


@dataclass(frozen=True)
class OpenLoopSchedule:
    """Piecewise-constant ``tau_uc``: zero before the first step, then each step's ``tau`` from its time."""

    steps: tuple[ForceStep, ...]

    def __post_init__(self):
        if not self.steps:
            raise ConfigError("an open-loop schedule needs at least one force step", key="open_loop")
        previous = -math.inf
        for i, step in enumerate(self.steps):
            if not (math.isfinite(step.t) and step.t >= 0.0):
                raise ConfigError(f"t must be finite and >= 0, got {step.t}", key=f"open_loop[{i}].t")
            if step.t <= previous:
                raise ConfigError(f"times must increase, {step.t} follows {previous}", key=f"open_loop[{i}].t")
            if len(step.tau) != 3 or not all(math.isfinite(v) for v in step.tau):
                raise ConfigError(f"X, Y, N must be 3 finite numbers, got {step.tau}", key=f"open_loop[{i}]")
            previous = step.t

    @classmethod
    def from_arrays(cls, t, X, Y, N) -> OpenLoopSchedule:
        """From the four equal-length arrays of the node parameters ``open_loop.t/X/Y/N``."""
        t, X, Y, N = (list(map(float, a)) for a in (t, X, Y, N))
        if not len(t) == len(X) == len(Y) == len(N):
            raise ConfigError(
                f"open_loop.t, .X, .Y and .N must have the same length, got {len(t)}, {len(X)}, {len(Y)}, {len(N)}",
                key="open_loop",
            )
        return cls(tuple(ForceStep(ti, (x, y, n)) for ti, x, y, n in zip(t, X, Y, N)))

    def arrays(self) -> dict[str, list[float]]:
        """``{"t": [...], "X": [...], "Y": [...], "N": [...]}``: the node parameters."""
        return {
            "t": [s.t for s in self.steps],
            "X": [s.tau[0] for s in self.steps],
            "Y": [s.tau[1] for s in self.steps],
            "N": [s.tau[2] for s in self.steps],
        }

    def indexed(self, rate: float) -> OpenLoopDemand:
        """The schedule on the control steps of ``rate`` (Hz)."""
        return OpenLoopDemand([step_at(s.t, rate) for s in self.steps], [s.tau for s in self.steps])


class OpenLoopDemand:
    """``tau_uc`` per control step ``k`` of one schedule at one rate."""

    def __init__(self, ks: list[int], taus: list[tuple[float, float, float]]):
        self._ks = ks
        self._taus = taus

    def at(self, k: int) -> tuple[float, float, float]:
        i = bisect.bisect_right(self._ks, k) - 1
        return (0.0, 0.0, 0.0) if i < 0 else self._taus[i]
