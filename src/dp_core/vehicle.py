"""Low-speed 3-DOF vehicle model in an ocean current, eqs. (1), (5) and (22).

States are ``eta = [n, e, psi]`` (NED position in m, heading in rad) and
``nu = [u, v, r]`` (body surge and sway velocity in m/s, yaw rate in rad/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _validate
from .errors import ConfigError

DOF = ("surge", "sway", "yaw")


@dataclass(frozen=True)
class Current:
    """A constant, irrotational ocean current.

    ``speed`` ``V_c`` is in m/s; ``direction`` ``beta_c`` is the NED angle (rad)
    of the direction the water flows toward.
    """

    speed: float = 0.0
    direction: float = 0.0

    def __post_init__(self):
        if not (math.isfinite(self.speed) and self.speed >= 0.0):
            raise ConfigError(f"current speed must be finite and >= 0, got {self.speed}", key="current.speed")
        if not math.isfinite(self.direction):
            raise ConfigError("current direction must be finite", key="current.direction_deg")

    @property
    def ned(self) -> tuple[float, float]:
        """Current velocity ``[V_c cos beta_c, V_c sin beta_c]`` in NED, m/s."""
        return self.speed * math.cos(self.direction), self.speed * math.sin(self.direction)

    def body(self, psi: float) -> np.ndarray:
        """``nu_c = R^T(psi) [V_c cos beta_c, V_c sin beta_c, 0]^T``, eq. (5)."""
        vn, ve = self.ned
        c, s = math.cos(psi), math.sin(psi)
        return np.array([c * vn + s * ve, -s * vn + c * ve, 0.0])


@dataclass(frozen=True)
class VehicleModel:
    """Diagonal mass ``M`` and linear damping ``D`` of eq. (5).

    ``mass`` is ``[m_u, m_v, m_r]`` (kg, kg, kg m^2) including added mass;
    ``damping`` is ``[d_u, d_v, d_r]`` (N s/m, N s/m, N m s/rad).
    """

    mass: tuple[float, float, float]
    damping: tuple[float, float, float]

    def __post_init__(self):
        for name, values in (("mass", self.mass), ("damping", self.damping)):
            if len(values) != 3:
                raise ConfigError(f"{name} needs 3 entries (surge, sway, yaw), got {len(values)}", key=name)
            for dof, value in zip(DOF, values):
                if not (math.isfinite(value) and value > 0.0):
                    raise ConfigError(f"{name} must be finite and > 0, got {value}", key=f"{name}.{dof}")
        object.__setattr__(self, "mass", tuple(float(v) for v in self.mass))
        object.__setattr__(self, "damping", tuple(float(v) for v in self.damping))

    @classmethod
    def from_time_constants(cls, T_v, K_v) -> VehicleModel:
        """Build ``M`` and ``D`` from the first-order velocity models (22).

        ``G_v = K_v / (T_v s + 1)`` and ``m nu_dot + d nu = tau`` give
        ``d = 1 / K_v`` and ``m = T_v / K_v`` per DOF.
        """
        T_v = tuple(float(t) for t in T_v)
        K_v = tuple(float(k) for k in K_v)
        for name, values in (("T_v", T_v), ("K_v", K_v)):
            if len(values) != 3:
                raise ConfigError(f"{name} needs 3 entries (surge, sway, yaw)", key=name)
            for dof, value in zip(DOF, values):
                if not (math.isfinite(value) and value > 0.0):
                    raise ConfigError(f"{name} must be finite and > 0, got {value}", key=f"{dof}.{name}")
        return cls(mass=tuple(t / k for t, k in zip(T_v, K_v)), damping=tuple(1.0 / k for k in K_v))

    @property
    def M(self) -> np.ndarray:
        return np.diag(self.mass)

    @property
    def D(self) -> np.ndarray:
        return np.diag(self.damping)

    @property
    def T_v(self) -> np.ndarray:
        """Open-loop velocity time constants ``m / d`` (s), eq. (22)."""
        return np.array(self.mass) / np.array(self.damping)

    @property
    def K_v(self) -> np.ndarray:
        """Open-loop velocity gains ``1 / d``, eq. (22)."""
        return 1.0 / np.array(self.damping)

    def derivative(self, eta, nu, tau, current: Current = Current()) -> tuple[np.ndarray, np.ndarray]:
        """``(eta_dot, nu_dot)`` of eqs. (1) and (5): ``M nu_dot + D (nu - nu_c) = tau``."""
        eta = _validate.vector("eta", eta, 3)
        nu = _validate.vector("nu", nu, 3)
        tau = _validate.vector("tau", tau, 3)
        x = self._rhs(tuple(eta) + tuple(nu), tuple(tau), current.ned)
        return np.array(x[:3]), np.array(x[3:])

    def _rhs(self, x, tau, vc):
        """Right-hand side on a flat tuple state ``(n, e, psi, u, v, r)``.

        Plain floats rather than numpy: the reference simulation calls this
        40 times per control step, where numpy's per-call overhead dominates.
        """
        _, _, psi, u, v, r = x
        m_u, m_v, m_r = self.mass
        d_u, d_v, d_r = self.damping
        c = math.cos(psi)
        s = math.sin(psi)
        u_c = c * vc[0] + s * vc[1]
        v_c = -s * vc[0] + c * vc[1]
        return (
            c * u - s * v,
            s * u + c * v,
            r,
            (tau[0] - d_u * (u - u_c)) / m_u,
            (tau[1] - d_v * (v - v_c)) / m_v,
            (tau[2] - d_r * r) / m_r,
        )

    def step(self, eta, nu, tau, dt: float, substeps: int = 1, current: Current = Current()):
        """Integrate eqs. (1) and (5) over ``dt`` with ``substeps`` fixed RK4 steps.

        ``tau`` is held constant over the interval (zero-order hold).
        Returns ``(eta, nu)`` as arrays.
        """
        eta = _validate.vector("eta", eta, 3)
        nu = _validate.vector("nu", nu, 3)
        tau = _validate.vector("tau", tau, 3)
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be finite and > 0, got {dt}")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps}")
        x = self.integrate(tuple(eta) + tuple(nu), tuple(tau), dt, int(substeps), current.ned)
        return np.array(x[:3]), np.array(x[3:])

    def integrate(self, x, tau, dt, substeps, vc):
        """Fixed-step RK4 on the flat state tuple; the unchecked inner loop of :meth:`step`.

        Written out by hand over plain floats (the same arithmetic as
        :meth:`_rhs`): the reference simulation and the simulator node spend
        most of their time here, and loops over tuples cost twice as much.
        """
        m_u, m_v, m_r = self.mass
        d_u, d_v, d_r = self.damping
        X, Y, N = tau
        vn, ve = vc
        cos = math.cos
        sin = math.sin
        h = dt / substeps
        h2 = 0.5 * h
        h6 = h / 6.0
        n, e, psi, u, v, r = x
        for _ in range(substeps):
            # k1
            c = cos(psi)
            s = sin(psi)
            a1 = c * u - s * v
            b1 = s * u + c * v
            p1 = r
            u1 = (X - d_u * (u - (c * vn + s * ve))) / m_u
            v1 = (Y - d_v * (v - (c * ve - s * vn))) / m_v
            r1 = (N - d_r * r) / m_r
            # k2
            uu = u + h2 * u1
            vv = v + h2 * v1
            rr = r + h2 * r1
            c = cos(psi + h2 * p1)
            s = sin(psi + h2 * p1)
            a2 = c * uu - s * vv
            b2 = s * uu + c * vv
            p2 = rr
            u2 = (X - d_u * (uu - (c * vn + s * ve))) / m_u
            v2 = (Y - d_v * (vv - (c * ve - s * vn))) / m_v
            r2 = (N - d_r * rr) / m_r
            # k3
            uu = u + h2 * u2
            vv = v + h2 * v2
            rr = r + h2 * r2
            c = cos(psi + h2 * p2)
            s = sin(psi + h2 * p2)
            a3 = c * uu - s * vv
            b3 = s * uu + c * vv
            p3 = rr
            u3 = (X - d_u * (uu - (c * vn + s * ve))) / m_u
            v3 = (Y - d_v * (vv - (c * ve - s * vn))) / m_v
            r3 = (N - d_r * rr) / m_r
            # k4
            uu = u + h * u3
            vv = v + h * v3
            rr = r + h * r3
            c = cos(psi + h * p3)
            s = sin(psi + h * p3)
            a4 = c * uu - s * vv
            b4 = s * uu + c * vv
            p4 = rr
            u4 = (X - d_u * (uu - (c * vn + s * ve))) / m_u
            v4 = (Y - d_v * (vv - (c * ve - s * vn))) / m_v
            r4 = (N - d_r * rr) / m_r
            n += h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            e += h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            psi += h6 * (p1 + 2.0 * p2 + 2.0 * p3 + p4)
            u += h6 * (u1 + 2.0 * u2 + 2.0 * u3 + u4)
            v += h6 * (v1 + 2.0 * v2 + 2.0 * v3 + v4)
            r += h6 * (r1 + 2.0 * r2 + 2.0 * r3 + r4)
        return (n, e, psi, u, v, r)
