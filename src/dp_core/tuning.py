"""Analytic tuning rules (22)-(25) and the stability conditions (20), (21), (29).

Given the open-loop velocity model ``G_v = K_v / (T_v s + 1)`` (22) of each DOF:

* (23) ``T_I = beta T_v`` with ``beta = 0.2``;
* (24) ``K_p = K_pc = [(2/beta - 1) + sqrt((2/beta - 1)^2 - 1)] / K_v``;
* (25) ``P = rho / T_v`` with ``0 < rho < 1`` ("closer to 1/T_v is faster").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .controller import ControllerGains
from .errors import TuningError
from .vehicle import DOF, VehicleModel


def critical_gain(K_v: float, beta: float) -> float:
    """``K_pc`` of eq. (24): the smallest ``K_p`` giving real velocity-loop poles above the PI zero."""
    if not 0.0 < beta < 1.0:
        raise TuningError("(23)", f"beta must lie in (0, 1) so that T_I = beta T_v < T_v, got beta = {beta}")
    g = 2.0 / beta - 1.0
    return (g + math.sqrt(g * g - 1.0)) / K_v


def tune(T_v, K_v, beta: float = 0.2, rho: float = 0.99) -> ControllerGains:
    """Apply rules (23)-(25) per DOF and check the result against (20), (21) and (29)."""
    T_v = _triple("T_v", T_v)
    K_v = _triple("K_v", K_v)
    if not 0.0 < rho < 1.0:
        raise TuningError("(25)", f"position factor rho must lie in (0, 1) so that 0 < P < 1/T_v, got rho = {rho}")
    gains = ControllerGains(
        K_p=tuple(critical_gain(k, beta) for k in K_v),
        T_I=tuple(beta * t for t in T_v),
        P=tuple(rho / t for t in T_v),
    )
    check_conditions(VehicleModel.from_time_constants(T_v, K_v), gains)
    return gains


def _triple(name, values) -> tuple[float, float, float]:
    values = tuple(float(v) for v in values)
    if len(values) != 3:
        raise TuningError("(22)", f"{name} needs 3 entries (surge, sway, yaw), got {len(values)}")
    for dof, value in zip(DOF, values):
        if not (math.isfinite(value) and value > 0.0):
            raise TuningError("(22)", f"{dof} {name} must be finite and > 0, got {value}")
    return values


def check_conditions(vehicle: VehicleModel, gains: ControllerGains, rtol: float = 1e-9) -> None:
    """Raise :class:`TuningError` naming the first violated condition and its numbers.

    (20): ``K_p > 0``, ``T_I > 0``, ``T_I != T_v`` (no pole-zero cancellation);
    (21): ``0 < P < 1/T_v``; (29): ``0 < 1/T_I != d/m``, ``0 < P < d/m``, ``K_p >= 0``.
    With ``d/m = 1/T_v`` (22), (29) restates (20) and (21) in the model's terms;
    it is checked separately so a caller sees which form failed. Equalities are
    judged to ``rtol``: ``T_v`` is recomputed as ``m/d`` and may round either way.
    """
    for i, dof in enumerate(DOF):
        K_p, T_I, P = gains.K_p[i], gains.T_I[i], gains.P[i]
        m, d = vehicle.mass[i], vehicle.damping[i]
        T_v = m / d
        if not K_p > 0.0:
            raise TuningError("(20)", f"{dof}: K_p = {K_p:.6g} must be > 0")
        if not T_I > 0.0:
            raise TuningError("(20)", f"{dof}: T_I = {T_I:.6g} s must be > 0")
        if math.isclose(T_I, T_v, rel_tol=rtol):
            raise TuningError("(20)", f"{dof}: T_I = {T_I:.6g} s equals T_v = {T_v:.6g} s (pole-zero cancellation)")
        if not 0.0 < P < 1.0 / T_v or math.isclose(P, 1.0 / T_v, rel_tol=rtol):
            raise TuningError("(21)", f"{dof}: P = {P:.6g} 1/s must lie in (0, 1/T_v = {1.0 / T_v:.6g})")
        if math.isclose(1.0 / T_I, d / m, rel_tol=rtol):
            raise TuningError("(29)", f"{dof}: 1/T_I = {1.0 / T_I:.6g} equals d/m = {d / m:.6g}")
        if not 0.0 < P < d / m or math.isclose(P, d / m, rel_tol=rtol):
            raise TuningError("(29)", f"{dof}: P = {P:.6g} must lie in (0, d/m = {d / m:.6g})")


@dataclass(frozen=True)
class LureSystem:
    """The linear part (27)/(28) of the Lur'e form of one DOF (Appendix B)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray

    @classmethod
    def for_dof(cls, m: float, d: float, K_p: float, T_I: float, P: float) -> LureSystem:
        A = np.array([[-d / m, 0.0, 0.0], [1.0 / m, 0.0, 0.0], [0.0, 0.0, -1.0 / T_I]])
        B = np.array([1.0, 0.0, -1.0 / K_p])
        C = np.array([K_p / m, K_p * P, K_p / T_I])
        return cls(A, B, C)

    def G_T(self, omega) -> np.ndarray:
        """``G_T(j omega) = 1 + C (j omega I - A)^-1 B`` on a grid of frequencies (rad/s)."""
        omega = np.asarray(omega, dtype=float)
        s = 1j * omega[:, None, None] * np.eye(3) - self.A
        x = np.linalg.solve(s, np.broadcast_to(self.B, (len(omega), 3))[..., None])[..., 0]
        return 1.0 + x @ self.C


def lure_systems(vehicle: VehicleModel, gains: ControllerGains) -> dict[str, LureSystem]:
    """The system (27)/(28) for each DOF."""
    return {
        dof: LureSystem.for_dof(vehicle.mass[i], vehicle.damping[i], gains.K_p[i], gains.T_I[i], gains.P[i])
        for i, dof in enumerate(DOF)
    }
