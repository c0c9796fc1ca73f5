"""Fixed thrusters and the configuration matrix ``B`` of eq. (8).

A thruster at body position ``(x, y)`` pushing along the unit direction
``(c_x, c_y)`` with force ``u`` gives ``X = c_x u``, ``Y = c_y u`` and
``N = x Y - y X = (x c_y - y c_x) u``. Stacking these columns gives ``B`` for any
number of thrusters; the paper's X configuration gives eq. (26) exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError


@dataclass(frozen=True)
class Thruster:
    """One fixed thruster.

    ``position`` is ``(x, y)`` in the body frame (m, forward and starboard);
    ``direction`` is the unit thrust direction ``(c_x, c_y)``; ``lower`` and
    ``upper`` are the force limits ``L`` and ``U`` (N).

    Its drive: ``time_constant`` ``T`` (s) of a first-order lag of the force and
    ``rate_limit`` ``R`` (N/s), ``u_dot = clamp((u_cmd - u) / T, -R, R)``. The
    defaults, 0 and infinity, give the paper's thruster: the force acts at once.
    """

    name: str
    position: tuple[float, float]
    direction: tuple[float, float]
    lower: float
    upper: float
    time_constant: float = 0.0
    rate_limit: float = math.inf

    def __post_init__(self):
        key = f"thrusters.{self.name}"
        if not self.name or not self.name.isidentifier():
            raise ConfigError(f"thruster name must be a non-empty identifier, got {self.name!r}", key="thrusters")
        values = (*self.position, *self.direction, self.lower, self.upper)
        if len(self.position) != 2 or len(self.direction) != 2:
            raise ConfigError("position and direction need 2 entries (x, y)", key=key)
        if not all(math.isfinite(v) for v in values):
            raise ConfigError("position, direction and limits must be finite", key=key)
        norm = math.hypot(*self.direction)
        if abs(norm - 1.0) > 1e-6:
            raise ConfigError(f"direction must be a unit vector, |d| = {norm:.6g}", key=f"{key}.direction")
        if not self.lower < self.upper:
            raise ConfigError(f"lower limit L = {self.lower} must be < upper limit U = {self.upper}", key=key)
        # A failed thruster, the watchdog and the paper's "no thrust" all command
        # 0 N, so 0 must be inside every box. One-way thrusters (L = 0 or U = 0)
        # are allowed here; the scaled method refuses them (strategies.Scaled).
        if not self.lower <= 0.0 <= self.upper:
            raise ConfigError(
                f"limits must satisfy L <= 0 <= U (0 N must be commandable), got L = {self.lower}, U = {self.upper}",
                key=key,
            )
        if not (math.isfinite(self.time_constant) and self.time_constant >= 0.0):
            raise ConfigError(f"must be finite and >= 0 s, got {self.time_constant}", key="time_constant")
        if math.isnan(self.rate_limit) or not self.rate_limit > 0.0:
            raise ConfigError(f"must be > 0 N/s, got {self.rate_limit}", key="rate_limit")

    @property
    def has_dynamics(self) -> bool:
        """True if its force lags or is rate limited (it is a state of the plant)."""
        return self.time_constant > 0.0 or math.isfinite(self.rate_limit)

    @property
    def column(self) -> tuple[float, float, float]:
        """This thruster's column of ``B``: ``(c_x, c_y, x c_y - y c_x)``."""
        x, y = self.position
        cx, cy = self.direction
        return (cx, cy, x * cy - y * cx)


@dataclass(frozen=True)
class ThrusterConfig:
    """An ordered set of thrusters; every per-thruster array follows this order."""

    thrusters: tuple[Thruster, ...]

    def __post_init__(self):
        if len(self.thrusters) < 3:
            raise ConfigError(f"at least 3 thrusters are needed for 3 DOF, got {len(self.thrusters)}", key="thrusters")
        names = [t.name for t in self.thrusters]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ConfigError(f"duplicate thruster names {dupes}", key="thrusters")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.thrusters)

    @property
    def L(self) -> np.ndarray:
        """Lower force limits (N), eq. (17)."""
        return np.array([t.lower for t in self.thrusters])

    @property
    def U(self) -> np.ndarray:
        """Upper force limits (N), eq. (17)."""
        return np.array([t.upper for t in self.thrusters])

    @property
    def time_constants(self) -> np.ndarray:
        """Force lag time constants ``T`` (s); 0: no lag."""
        return np.array([t.time_constant for t in self.thrusters])

    @property
    def rate_limits(self) -> np.ndarray:
        """Force rate limits ``R`` (N/s); infinity: none."""
        return np.array([t.rate_limit for t in self.thrusters])

    @property
    def dynamic(self) -> bool:
        """True if any thruster's force lags or is rate limited."""
        return any(t.has_dynamics for t in self.thrusters)

    @property
    def B(self) -> np.ndarray:
        """The 3 x n configuration matrix of eq. (8), ``tau = B u``."""
        return np.array([t.column for t in self.thrusters]).T

    def __len__(self) -> int:
        return len(self.thrusters)

    def index(self, thruster: str) -> int:
        """Resolve a thruster by name or decimal index; raise KeyError listing the valid names."""
        text = str(thruster).strip()
        if text in self.names:
            return self.names.index(text)
        if text.isdecimal() and int(text) < len(self.thrusters):
            return int(text)
        raise KeyError(
            f"unknown thruster {thruster!r}; valid names are {', '.join(self.names)} "
            f"or an index 0..{len(self.thrusters) - 1}"
        )


def x_configuration(l1: float = 0.6, l2: float = 0.4, limit: float = 150.0) -> ThrusterConfig:
    """The paper's four-thruster X configuration (Appendix A, eq. (26)).

    Thrusters sit at ``x = +-l2`` along and ``y = +-l1`` across the body,
    each pointing along its outward diagonal, with symmetric limits ``+-limit``.
    """
    r = math.sqrt(0.5)
    layout = (
        ("bow_port", (l2, -l1), (r, -r)),
        ("bow_starboard", (l2, l1), (r, r)),
        ("stern_port", (-l2, -l1), (-r, -r)),
        ("stern_starboard", (-l2, l1), (-r, r)),
    )
    return ThrusterConfig(tuple(Thruster(name, pos, d, -limit, limit) for name, pos, d in layout))
