"""Capability: a dynamic speed whose bisection never bracketed the limit is reported as a lower bound."""

from __future__ import annotations

import json
import warnings

import numpy as np

from dp_analysis.capability import case_label, polar_figure
from dp_core import capability as cap
from dp_core.config import load_controller, load_vehicle


def _dynamic(static_scale: float) -> cap.Capability:
    """The paper vehicle's dynamic sweep (scaled, 90 deg steps, short), started from ``static_scale`` x static."""
    vehicle = load_vehicle()
    gains = load_controller(vehicle=vehicle).gains
    settings = cap.DynamicSettings(duration=10.0, iterations=2)
    static = cap.static_capability(vehicle, ["scaled"], "current", 90.0)
    # A static answer far below the real limit puts the bisection's upper end where the loop surely holds.
    static = cap.Capability(
        static.directions_deg,
        static.level,
        static.load,
        tuple(cap.Case(c.method, c.failed, c.speed * static_scale, c.note) for c in static.cases),
    )
    jobs, assemble = cap.dynamic_jobs(vehicle, gains, ["scaled"], "current", 90.0, 0.5, settings, static)
    return assemble([cap.run_dynamic_job(j) for j in jobs])


def test_upper_end_that_holds_is_a_lower_bound_in_the_json_and_the_legend(tmp_path):
    result = _dynamic(0.01)
    doc = json.loads(json.dumps(result.to_json()))
    for r in doc["results"]:
        assert r["bounded_above"] is False
        assert r["lower_bound_directions_deg"] == [0.0, 90.0, 180.0, 270.0]
    assert all("lower bound" in case_label(c) for c in result.cases)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a glyph missing from the font would warn
        polar_figure(result, "scaled", tmp_path / "cap.png", "t")
    assert (tmp_path / "cap.png").stat().st_size > 0


def test_bracketed_limits_are_bounded_above():
    result = _dynamic(1.0)
    intact = next(c for c in result.cases if c.failed is None)
    assert np.all(intact.bounded)
    r = result.to_json()["results"][0]
    assert r["bounded_above"] is True and "lower_bound_directions_deg" not in r
    assert "lower bound" not in case_label(intact)


def test_static_results_are_bounded_above():
    static = cap.static_capability(load_vehicle(), ["scaled"], "current", 90.0)
    assert all(r["bounded_above"] is True for r in static.to_json()["results"])
