"""Fault accommodation on top of the allocator: effectiveness per thruster and known (stuck) forces.

A failed thruster's column is removed (effectiveness 0); a degraded one is
scaled, ``B_eff = B diag(e)`` (its ``B†`` computed and rank-checked like any
other configuration); a stuck thruster's column is removed and the force it
holds, ``tau_s = b_i F``, is a known disturbance: the allocator distributes
``tau_uc - tau_s`` over the others, and the force delivered,
``tau_d = alpha (tau_uc - tau_s) + tau_s``, is what feeds the anti-windup
filter (Fig. 3). That ``tau_d`` is not along ``tau_uc`` in general (``tau_s``
need not be), so its scale and direction error are measured against
``tau_uc`` itself, not against the shifted demand the strategy saw.
"""

from __future__ import annotations

import math

from ._validate import as3
from .allocation import Allocation, Allocator, AllocatorConfiguration, direction_metrics
from .errors import InputError
from .inputs import clamp_estimates


class Accommodation:
    """The allocator and what is known of each thruster: effectiveness and stuck force."""

    def __init__(self, allocator: Allocator):
        self.allocator = allocator
        n = len(allocator.config)
        self.n = n
        self.effectiveness = [1.0] * n
        self.known_force = [0.0] * n  # N, the force a stuck thruster holds (0 otherwise)
        self._columns = allocator.config.B.T.tolist()
        self._L = allocator.config.L.tolist()
        self._U = allocator.config.U.tolist()
        self._bias: tuple[float, float, float] | None = None

    @property
    def healthy(self) -> tuple[bool, ...]:
        return tuple(e > 0.0 for e in self.effectiveness)

    def check(self, effectiveness, known_force=None) -> tuple[list[float], list[float]]:
        """``(e, f)`` as lists, or InputError: n numbers in [0, 1], and n finite forces (N) or none."""
        e = [float(v) for v in effectiveness]
        if len(e) != self.n or not all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in e):
            raise InputError(f"effectiveness must be {self.n} numbers in [0, 1], got {list(effectiveness)}")
        f = [0.0] * self.n if known_force is None or len(known_force) == 0 else [float(v) for v in known_force]
        if len(f) != self.n or not all(math.isfinite(v) for v in f):
            raise InputError(f"known_force must be {self.n} finite numbers (N), got {list(known_force)}")
        # A stuck thruster holds what it could give: an estimate a little past a limit is the limit,
        # one far past it is refused (only a removed thruster can hold a force).
        held = clamp_estimates([fi if ei == 0.0 else 0.0 for fi, ei in zip(f, e)], self._L, self._U, "known_force")
        return e, held

    def configure(self, effectiveness, known_force=None) -> AllocatorConfiguration:
        """Adopt ``effectiveness`` (0 removed, 1 healthy) and stuck forces, or raise and change nothing."""
        e, f = self.check(effectiveness, known_force)
        configuration = self.allocator.set_effectiveness(e)
        self.effectiveness = e
        self.known_force = f
        bias = [sum(c[j] * fi for c, fi in zip(self._columns, f)) for j in range(3)]
        self._bias = as3(bias) if any(fi != 0.0 for fi in f) else None
        return configuration

    def set(self, index: int, effectiveness: float, known_force: float = 0.0) -> AllocatorConfiguration:
        """Change one thruster; raise (UnderactuatedError, InputError) and change nothing if refused."""
        e = list(self.effectiveness)
        f = list(self.known_force)
        e[index] = float(effectiveness)
        f[index] = float(known_force)
        return self.configure(e, f)

    @property
    def bias(self) -> tuple[float, float, float] | None:
        """The known disturbance ``tau_s`` of stuck thrusters (N, N, N m), or None."""
        return self._bias

    def allocate(self, tau_uc, anti_windup: bool = True) -> Allocation:
        """The allocator's step, with the known stuck forces taken off the demand and added to ``tau_d``."""
        bias = self._bias
        if bias is None:
            return self.allocator.allocate(tau_uc, anti_windup)
        X, Y, N = (float(v) for v in tau_uc)
        a = self.allocator.allocate((X - bias[0], Y - bias[1], N - bias[2]), anti_windup)
        tau_d = as3(t + b for t, b in zip(a.tau_d, bias))
        # The strategy's alpha scales tau_uc - tau_s; what is reported is tau_d against tau_uc. A scale back
        # on the others is still a limit shaping u, even where tau_s makes up for it along tau_uc.
        scale, angle = direction_metrics((X, Y, N), tau_d, self.allocator.authority)
        limited = a.limited or a.alpha < 1.0
        return a._replace(alpha=scale, tau_uc=(X, Y, N), tau_d=tau_d, direction_error=angle, limited=limited)
