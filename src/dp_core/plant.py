"""The simulated vehicle with its thrusters: what the simulator node and the reference run share."""

from __future__ import annotations

import math

import numpy as np

from . import _validate
from .errors import InputError
from .thrusters import ThrusterConfig
from .vehicle import Current, VehicleModel, WindLoad


class Plant:
    """Vehicle (1)/(5) driven by thruster forces through the nominal ``B`` (8), in current and wind.

    Commanded forces are clipped to each thruster's ``[L, U]`` and zeroed for
    a physically failed thruster before they act: a real thruster cannot
    exceed its limits, whatever the allocator asked for.
    """

    def __init__(self, vehicle: VehicleModel, thrusters: ThrusterConfig, current: Current = Current(),
                 eta=(0.0, 0.0, 0.0), nu=(0.0, 0.0, 0.0), wind: WindLoad | None = None):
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
        self.failed = [False] * len(thrusters)
        self.x = tuple(_validate.vector("eta", eta, 3).tolist()) + tuple(_validate.vector("nu", nu, 3).tolist())

    @property
    def eta(self) -> tuple[float, float, float]:
        return self.x[:3]

    @property
    def nu(self) -> tuple[float, float, float]:
        return self.x[3:]

    def set_failed(self, index: int, failed: bool = True) -> None:
        self.failed[index] = bool(failed)

    def applied_forces(self, u_cmd) -> tuple[float, ...]:
        """Forces that actually act: clipped to ``[L, U]``, 0 N for failed thrusters."""
        if len(u_cmd) != len(self._L):
            raise InputError(f"u_cmd must have {len(self._L)} entries (one per thruster), got {len(u_cmd)}")
        out = []
        for u, lo, hi, failed in zip(u_cmd, self._L, self._U, self.failed):
            u = float(u)
            if not math.isfinite(u):
                raise InputError(f"u_cmd must be finite, got {list(u_cmd)}")
            out.append(0.0 if failed else (lo if u < lo else hi if u > hi else u))
        return tuple(out)

    def generalised_force(self, u) -> tuple[float, float, float]:
        """``tau = B u``, eq. (8), with the full (physical) configuration matrix."""
        X, Y, N = (sum(b * f for b, f in zip(row, u)) for row in self._B_rows)
        return X, Y, N

    def step(self, u_cmd, dt: float, substeps: int) -> tuple[float, ...]:
        """Hold the commanded forces over ``dt`` and integrate; returns the applied forces."""
        u = self.applied_forces(u_cmd)
        self.x = self.vehicle.integrate(self.x, self.generalised_force(u), dt, substeps, self._vc, self._wind)
        return u

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array(self.eta), np.array(self.nu)
