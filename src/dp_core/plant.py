"""The simulated vehicle with its thrusters: what the simulator node and the reference run share."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _validate
from .coupled import VesselModel
from .errors import ConfigError, InputError
from .integrator import rk4_system
from .thrusters import ThrusterConfig
from .vehicle import Current, WindLoad

#: The physical fault kinds of a thruster (scenario key ``kind``).
FAULT_KINDS = ("failed", "stuck", "degraded")


@dataclass(frozen=True)
class Feedback:
    """The thrusters' force feedback, a sensor: the forces that acted plus seeded Gaussian noise.

    ``present`` false: the thrusters report nothing (every reported force is
    NaN, "no measurement"); ``noise_std`` is the standard deviation (N) of the
    independent noise on each reported force; ``seed`` seeds its generator,
    so a run is repeatable and the node graph draws the same numbers as the
    reference simulation.
    """

    present: bool = True
    noise_std: float = 0.0
    seed: int = 0

    def __post_init__(self):
        if not (math.isfinite(self.noise_std) and self.noise_std >= 0.0):
            raise ConfigError(f"must be finite and >= 0, got {self.noise_std}", key="feedback.noise_std")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"must be an integer >= 0, got {self.seed!r}", key="feedback.seed")


@dataclass(frozen=True)
class ThrusterFault:
    """What a faulty thruster does, whatever it is commanded.

    ``failed``: 0 N. ``stuck``: the constant ``force`` (N); ``None`` means the
    force it gave at the step before the fault (it freezes where it was; 0 N
    at the first step). ``degraded``: ``efficiency`` times
    the commanded force after clipping to ``[L, U]``, ``0 < efficiency < 1``.
    """

    kind: str = "failed"
    force: float | None = None
    efficiency: float = 0.0

    def __post_init__(self):
        if self.kind not in FAULT_KINDS:
            raise ConfigError(f"must be one of {', '.join(FAULT_KINDS)}, got {self.kind!r}", key="kind")
        if self.kind == "degraded" and not (0.0 < self.efficiency < 1.0):
            raise ConfigError(f"must lie in (0, 1) for a degraded thruster, got {self.efficiency}", key="efficiency")
        if self.force is not None and not math.isfinite(self.force):
            raise ConfigError(f"must be finite, got {self.force}", key="force")


class Plant:
    """Vehicle (1)/(5) driven by thruster forces through the nominal ``B`` (8), in current and wind.

    Commanded forces are clipped to each thruster's ``[L, U]`` before they
    act, and then changed by a physical fault (0 N failed, a constant force
    stuck, ``efficiency`` times the clipped command degraded): a real thruster
    cannot exceed its limits, whatever the allocator asked for.

    A thruster with a drive (``time_constant`` or ``rate_limit``) does not give
    that force at once: its force ``u`` is a state, integrated in the same RK4
    as the vessel, ``u_dot = clamp((u_target - u) / T, -R, R)`` with the
    clipped, faulted command as ``u_target``. A rate limit without a lag is
    the exact ramp toward the target. Each substep's force is kept between its
    start and its target, so it never leaves ``[L, U]``; the scenario loader
    refuses a lag shorter than the substep, which RK4 could not follow.
    """

    def __init__(
        self,
        vehicle: VesselModel,
        thrusters: ThrusterConfig,
        current: Current = Current(),  # noqa: B008 - frozen dataclass: one immutable default is safe
        eta=(0.0, 0.0, 0.0),
        nu=(0.0, 0.0, 0.0),
        feedback: Feedback = Feedback(),
        wind: WindLoad | None = None,
    ):
        self.vehicle = vehicle
        self.thrusters = thrusters
        self.current = current
        self._vc = current.ned
        #: The wind load, or None (no wind section or no wind): it turns with psi, so it
        #: enters the integrator's every stage rather than tau.
        self.wind = wind
        self._wind = None if wind is None else wind.terms
        self._B_rows = tuple(tuple(row) for row in thrusters.B.tolist())
        self._L = tuple(thrusters.L.tolist())
        self._U = tuple(thrusters.U.tolist())
        self._dynamic = thrusters.dynamic
        self._lags = tuple(thrusters.time_constants.tolist())
        self._rates = tuple(thrusters.rate_limits.tolist())
        self._driven = tuple(t.has_dynamics for t in thrusters.thrusters)
        self._g = vehicle.dynamics(self._vc, self._wind) if self._dynamic else None
        n = len(thrusters)
        self.faults: list[ThrusterFault | None] = [None] * n
        self._stuck: list[float] = [0.0] * n  # the held force of each stuck thruster
        self.last_applied: tuple[float, ...] = (0.0,) * n  # the forces of the last step
        self.feedback = feedback
        self._rng = np.random.default_rng(feedback.seed)
        self.x = tuple(_validate.vector("eta", eta, 3).tolist()) + tuple(_validate.vector("nu", nu, 3).tolist())

    @property
    def eta(self) -> tuple[float, float, float]:
        return self.x[:3]

    @property
    def nu(self) -> tuple[float, float, float]:
        return self.x[3:]

    @property
    def failed(self) -> list[bool]:
        """Per thruster: true when a physical fault of any kind is present."""
        return [f is not None for f in self.faults]

    def check_fault(self, index: int, fault: ThrusterFault | None) -> None:
        """Raise ConfigError unless ``fault`` can act on thruster ``index``: a stuck force within its ``[L, U]``.

        A thruster cannot hold more than it can give; a stuck force beyond
        the limits would put that force on the hull (1e308 N, fuzzing found).
        """
        if not 0 <= index < len(self.faults):
            raise ConfigError(f"thruster index must be in 0..{len(self.faults) - 1}, got {index}", key="thruster")
        if fault is not None and fault.kind == "stuck" and fault.force is not None:
            lo, hi = self._L[index], self._U[index]
            if not lo <= fault.force <= hi:
                raise ConfigError(
                    f"a stuck force must lie within the thruster's limits [{lo:g}, {hi:g}] N, got {fault.force}",
                    key="stuck_force",
                )

    def set_fault(self, index: int, fault: ThrusterFault | None) -> None:
        """Apply a physical fault from the next step; ``None`` restores the thruster; ConfigError changes nothing."""
        self.check_fault(index, fault)
        self.faults[index] = fault
        if fault is not None and fault.kind == "stuck":
            self._stuck[index] = self.last_applied[index] if fault.force is None else float(fault.force)

    def stuck_force(self, index: int) -> float:
        """The force a stuck thruster holds (N)."""
        return self._stuck[index]

    def applied_forces(self, u_cmd) -> list[float]:
        """Forces that actually act: clipped to ``[L, U]``, then changed by each thruster's fault."""
        if len(u_cmd) != len(self._L):
            raise InputError(f"u_cmd must have {len(self._L)} entries (one per thruster), got {len(u_cmd)}")
        out = []
        for u, lo, hi in zip(u_cmd, self._L, self._U):
            u = float(u)
            if not math.isfinite(u):
                raise InputError(f"u_cmd must be finite, got {list(u_cmd)}")
            out.append(lo if u < lo else hi if u > hi else u)
        return out if not any(self.faults) else self._faulty(out)

    def _faulty(self, clipped: list[float]) -> list[float]:
        for i, fault in enumerate(self.faults):
            if fault is None:
                continue
            if fault.kind == "failed":
                clipped[i] = 0.0
            elif fault.kind == "degraded":
                clipped[i] = fault.efficiency * clipped[i]
            else:
                clipped[i] = self._stuck[i]
        return clipped

    def check_command(self, u_cmd) -> None:
        """Raise InputError unless ``u_cmd`` has one finite entry per thruster (no state changes)."""
        if len(u_cmd) != len(self._L):
            raise InputError(f"u_cmd must have {len(self._L)} entries (one per thruster), got {len(u_cmd)}")
        if not all(math.isfinite(float(u)) for u in u_cmd):
            raise InputError(f"u_cmd must be finite, got {list(u_cmd)}")

    def measure(self, u_applied) -> tuple[float, ...]:
        """The thruster feedback for the forces that acted: plus noise, or NaN when absent."""
        fb = self.feedback
        if not fb.present:
            return (math.nan,) * len(u_applied)
        if fb.noise_std == 0.0:
            return tuple(u_applied)
        noise = self._rng.standard_normal(len(u_applied)) * fb.noise_std
        return tuple(float(u + w) for u, w in zip(u_applied, noise))

    def generalised_force(self, u) -> tuple[float, float, float]:
        """``tau = B u``, eq. (8), with the full (physical) configuration matrix."""
        X, Y, N = (sum(b * f for b, f in zip(row, u)) for row in self._B_rows)
        return X, Y, N

    def step(self, u_cmd, dt: float, substeps: int) -> tuple[float, ...]:
        """Hold the commanded forces over ``dt`` and integrate; returns the forces acting at its end (true, N)."""
        target = tuple(self.applied_forces(u_cmd))
        if not self._dynamic:
            u = self.last_applied = target
            self.x = self.vehicle.integrate(self.x, self.generalised_force(u), dt, substeps, self._vc, self._wind)
            return u
        h = dt / substeps
        u = tuple(a if driven else t for a, t, driven in zip(self.last_applied, target, self._driven))
        x = self.x
        for _ in range(substeps):
            z = rk4_system(self._joint(target, u), x + u + (0.0,), h, 1)
            x = z[:6]
            u = tuple(self._advance(i, a, b, t, h) for i, (a, b, t) in enumerate(zip(u, z[6:-1], target)))
        self.x = x
        self.last_applied = u
        return u

    def _advance(self, i: int, start: float, integrated: float, target: float, h: float) -> float:
        """Thruster ``i``'s force after one substep ``h`` from ``start``: kept between ``start`` and ``target``."""
        if self._lags[i] == 0.0:  # a rate limit alone: the exact ramp
            step = self._rates[i] * h if self._driven[i] else math.inf
            return start + min(max(target - start, -step), step)
        return min(max(integrated, min(start, target)), max(start, target))

    def _joint(self, target, start):
        """The right-hand side of the vessel, the lagged forces and the substep's clock ``s``, ``target`` held.

        The state is ``(x, u, s)``. A lagged force is a state; a force with a
        rate limit alone is the exact ramp from ``start``, evaluated at ``s``;
        an instant thruster's is its target.
        """
        g = self._g
        rows = self._B_rows
        drives = tuple(zip(self._driven, self._lags, self._rates, start, target))
        n = len(target)

        def f(z):
            s = z[-1]
            forces = []
            u_dot = []
            for (driven, T, R, a, t), u in zip(drives, z[6 : 6 + n]):
                if driven and T > 0.0:
                    forces.append(u)
                    u_dot.append(max(-R, min(R, (t - u) / T)))
                else:
                    forces.append(a + min(max(t - a, -R * s), R * s) if driven else t)
                    u_dot.append(0.0)
            tau = tuple(sum(b * force for b, force in zip(row, forces)) for row in rows)
            return g(z[:6], tau) + tuple(u_dot) + (1.0,)

        return f

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array(self.eta), np.array(self.nu)
