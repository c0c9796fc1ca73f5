"""Fault accommodation (dp_core.accommodation): what is reported for a stuck thruster's tau_d."""

from __future__ import annotations

import math

import numpy as np

from dp_core.accommodation import Accommodation
from dp_core.config import load_vehicle

VEHICLE = load_vehicle()


def angle(a, b) -> float:
    """The angle between a and b in the authority-normalised metric the allocator reports in (rad)."""
    auth = np.array(VEHICLE.allocator().authority)
    x, y = np.asarray(a) / auth, np.asarray(b) / auth
    return math.acos(max(-1.0, min(1.0, x @ y / (np.linalg.norm(x) * np.linalg.norm(y)))))


def test_stuck_thruster_reports_the_direction_error_of_tau_d_against_tau_uc():
    acc = Accommodation(VEHICLE.allocator())
    acc.set(2, 0.0, 150.0)
    tau_uc = (400.0, -300.0, 50.0)  # past what the three others give: scaled back
    a = acc.allocate(tau_uc)
    tau_d = np.array(a.tau_d)
    # tau_d = alpha (tau_uc - tau_s) + tau_s is not along tau_uc ...
    assert angle(tau_d, tau_uc) > 1e-3
    # ... and the allocation says so, with the scale of tau_d along tau_uc in the same metric.
    assert math.isclose(a.direction_error, angle(tau_d, tau_uc), abs_tol=1e-9)
    auth = np.array(VEHICLE.allocator().authority)
    x, y = np.array(tau_uc) / auth, tau_d / auth
    assert math.isclose(a.alpha, x @ y / (x @ x), rel_tol=1e-9)
    assert a.saturated


def test_stuck_thruster_within_reach_reports_no_error():
    acc = Accommodation(VEHICLE.allocator())
    acc.set(2, 0.0, 40.0)
    a = acc.allocate((100.0, -50.0, 10.0))
    assert a.alpha == 1.0 and a.direction_error == 0.0 and not a.saturated
