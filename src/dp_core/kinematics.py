"""Kinematics of the horizontal plane, eq. (1): ``eta_dot = R(psi) nu``."""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError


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


def quaternion_of_yaw(psi: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of a rotation ``psi`` about the body z (down) axis."""
    return 0.0, 0.0, math.sin(0.5 * psi), math.cos(0.5 * psi)


def yaw_of_quaternion(x: float, y: float, z: float, w: float, *, tolerance: float = 1e-6) -> float:
    """Heading of a quaternion, in (-pi, pi]; raises InputError for a non-finite, zero or non-unit one."""
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(norm):
        raise InputError("orientation quaternion is not finite")
    if abs(norm - 1.0) > tolerance:
        raise InputError(f"orientation quaternion must be unit length, |q| = {norm:.6g}")
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def as_transmitted(psi: float) -> float:
    """The heading a receiver recovers from the quaternion of ``psi``.

    Headings travel as quaternions (Odometry, PoseStamped); the round trip
    wraps and can move the last bit. The reference simulation passes its
    headings through it too, so that it and the node graph compute with the
    very same numbers.
    """
    return yaw_of_quaternion(*quaternion_of_yaw(psi))
