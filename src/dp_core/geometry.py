"""Drawing geometry of the vessel, shared by the live markers and the bag animation.

Body frame ``(x, y)``: forward, starboard (m). World frame NED ``(n, e)``.
Nothing here is part of the model: the hull is an outline sized to enclose
the thrusters, for pictures only.
"""

from __future__ import annotations

import math

import numpy as np


def hull_outline(positions) -> np.ndarray:
    """A closed hull outline (k+1, 2) in the body frame that encloses the thruster positions.

    A pointed bow and a square stern, 25 % wider than the thrusters' extent
    and 30 % longer (at least 1.2 times the half-beam, so that it reads as a
    hull whatever the layout).
    """
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    half_beam = max(0.2, 1.25 * float(np.max(np.abs(p[:, 1])))) if len(p) else 0.4
    half_length = max(1.2 * half_beam, 1.3 * float(np.max(np.abs(p[:, 0])))) if len(p) else 0.5
    bow = half_length + 0.6 * half_beam
    return np.array(
        [
            (bow, 0.0),
            (half_length, half_beam),
            (-half_length, half_beam),
            (-half_length, -half_beam),
            (half_length, -half_beam),
            (bow, 0.0),
        ]
    )


def body_to_world(points, eta) -> np.ndarray:
    """Body-frame points (k, 2) at pose ``eta = (n, e, psi)`` to world (n, e)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    c, s = math.cos(eta[2]), math.sin(eta[2])
    return np.column_stack((eta[0] + c * p[:, 0] - s * p[:, 1], eta[1] + s * p[:, 0] + c * p[:, 1]))


def thrust_arrows(positions, directions, forces, limits, eta, length: float) -> np.ndarray:
    """World-frame arrows (n, 2, 2): from each thruster along its force, ``length`` m at the limit.

    The arrow shows the force on the vessel: along the thruster's direction for
    a positive force, against it for a negative one. ``limits`` is the
    magnitude a full-length arrow stands for (per thruster).
    """
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    d = np.asarray(directions, dtype=float).reshape(-1, 2)
    f = np.asarray(forces, dtype=float).reshape(-1)
    lim = np.asarray(limits, dtype=float).reshape(-1)
    scale = np.where(lim > 0, f / np.where(lim > 0, lim, 1.0), 0.0) * length
    start = body_to_world(p, eta)
    end = body_to_world(p + d * scale[:, None], eta)
    return np.stack((start, end), axis=1)


def limit_of(force: float, lower: float, upper: float) -> float:
    """The limit a force is measured against: ``U`` for a push, ``|L|`` for a pull."""
    return upper if force >= 0.0 else -lower
