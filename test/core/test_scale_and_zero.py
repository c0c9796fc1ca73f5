"""Units and degenerate demands: the polytope helpers of dp_core.allocation.ams give a geometry scaled by 1e3 or 1e-3
(kilonewton vessels, or millinewton models) the same answer up to that scale; a zero tau_uc has no direction."""

from __future__ import annotations

import numpy as np
import pytest

from dp_core.allocation.ams import polygon_area, polytope_vertices, polytope_volume, slice_polygon
from dp_core.config import load_vehicle

from .conftest import CONFIG

SCALES = (1e3, 1e-3, 1e-6)


def _sets():
    """``(A, lo, hi)`` of the scaled set and of the AMS of the paper and the six-thruster vehicles.

    The six-thruster vehicle's scaled set is flat (antiparallel one-way jets): its volume is round-off,
    compared against the size of the set rather than against itself.
    """
    out = []
    for name in ("vehicle.yaml", "vehicle_six.yaml"):
        cfg = load_vehicle(CONFIG / name).configurations().active
        out += [
            (cfg.pinv_box.A, cfg.pinv_box.lo, cfg.pinv_box.hi),
            (cfg.ams.slabs.A, cfg.ams.slabs.lo, cfg.ams.slabs.hi),
        ]
    return out


def assert_same_points(got: np.ndarray, want: np.ndarray) -> None:
    """The same set of points (any order), to round-off relative to the set's size."""
    assert got.shape == want.shape
    size = np.abs(want).max()
    for p in want:
        assert np.min(np.linalg.norm(got - p, axis=1)) <= 1e-9 * size


@pytest.mark.parametrize("s", SCALES)
@pytest.mark.parametrize("index", range(4))
def test_forces_scaled_scale_the_set(index, s):
    A, lo, hi = _sets()[index]
    base = polytope_vertices(A, lo, hi)
    assert len(base) >= 4
    assert_same_points(polytope_vertices(A, s * lo, s * hi), s * base)
    size = np.abs(base).max() * s
    volume = polytope_volume(A, s * lo, s * hi)
    assert volume == pytest.approx(s**3 * polytope_volume(A, lo, hi), rel=1e-9, abs=1e-9 * size**3)
    for axis in (0, 2):
        area = polygon_area(slice_polygon(A, lo, hi, axis))
        got = polygon_area(slice_polygon(A, s * lo, s * hi, axis))
        assert got == pytest.approx(s**2 * area, rel=1e-9, abs=1e-9 * size**2)


@pytest.mark.parametrize("s", SCALES)
@pytest.mark.parametrize("index", range(4))
def test_matrix_scaled_scales_the_set_inversely(index, s):
    A, lo, hi = _sets()[index]
    base = polytope_vertices(A, lo, hi)
    assert_same_points(polytope_vertices(s * A, lo, hi), base / s)
    size = np.abs(base).max() / s
    volume = polytope_volume(s * A, lo, hi)
    assert volume == pytest.approx(polytope_volume(A, lo, hi) / s**3, rel=1e-9, abs=1e-9 * size**3)
    for axis in (0, 2):
        area = polygon_area(slice_polygon(A, lo, hi, axis))
        got = polygon_area(slice_polygon(s * A, lo, hi, axis))
        assert got == pytest.approx(area / s**2, rel=1e-9, abs=1e-9 * size**2)


def test_methods_first_demand_of_a_zero_tau_uc_has_no_direction():
    from types import SimpleNamespace

    from dp_analysis.methods import first_demand
    from dp_analysis.methods_markdown import demand_text

    allocator = load_vehicle().allocator()
    eta_ref = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [5.0, 0.0, 0.0]])
    run = SimpleNamespace(eta_ref=eta_ref, tau_uc=np.zeros((3, 3)), healthy=np.ones((3, 4), bool), dt=0.05)
    d = first_demand(run, allocator)
    assert d["angle_deg"] is None and d["gain"] is None and d["tau_uc"] == [0.0, 0.0, 0.0]
    assert "is zero" in demand_text(d)
    run.tau_uc = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [100.0, 0.0, 0.0]])
    d = first_demand(run, allocator)
    assert d["angle_deg"] is not None and d["gain"] >= 1.0 - 1e-9 and "from a direction" in demand_text(d)
