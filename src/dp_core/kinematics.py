"""Kinematics of the horizontal plane, eq. (1): ``eta_dot = R(psi) nu``."""

from __future__ import annotations

import math

import numpy as np


def wrap_angle(angle: float) -> float:
    """Wrap an angle to (-pi, pi], the range used for the yaw error of eq. (6)."""
    wrapped = math.remainder(angle, 2.0 * math.pi)  # in [-pi, pi]
    return math.pi if wrapped == -math.pi else wrapped


def rotation(psi: float) -> np.ndarray:
    """Single-axis rotation ``R(psi)`` about the body z (down) axis, eq. (1)."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotated_error(eta_ref, eta) -> tuple[float, float, float]:
    """Position error in the body frame, ``e_p = R^T(psi) (eta_ref - eta)``, eq. (6).

    The yaw component is wrapped to (-pi, pi] so that a set-point of 179 deg seen
    from -179 deg is a 2 deg error, not 358 deg.
    """
    n_ref, e_ref, psi_ref = eta_ref
    n, e, psi = eta
    dn = n_ref - n
    de = e_ref - e
    c, s = math.cos(psi), math.sin(psi)
    return (c * dn + s * de, -s * dn + c * de, wrap_angle(psi_ref - psi))
