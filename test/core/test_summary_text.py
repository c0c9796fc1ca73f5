"""The text summary of dp-run, dp-replay and dp-reference: heading in degrees, IAE in unit-seconds; JSON stays SI."""

from __future__ import annotations

import copy
import math

from dp_analysis.replay import format_metrics
from dp_core.cli import format_summary

RESULT = {
    "scenario": "s",
    "steps": 10,
    "sim_time": 0.5,
    "iae": {"n": 71.29, "e": 46.64, "psi": math.pi / 2},
    "final_error": {"n": 0.25, "e": 0.5, "psi": math.radians(2.0)},
    "max_overshoot": {"n": 1.5, "e": 0.0, "psi": math.radians(10.0)},
    "max_abs_thrust": {"a": 150.0},
    "thrust_limit_violations": 0,
    "min_alpha": 1.0,
    "saturated_fraction": 0.0,
}


def _line(text: str, key: str) -> str:
    return next(line for line in text.splitlines() if line.strip().startswith(key + " "))


def test_iae_in_unit_seconds_and_heading_in_degrees():
    before = copy.deepcopy(RESULT)
    text = format_summary(RESULT)
    assert _line(text, "iae").split(None, 1)[1] == "n 71.29 m s, e 46.64 m s, psi 90 deg s"
    assert _line(text, "final_error").split(None, 1)[1] == "n 0.25 m, e 0.5 m, psi 2 deg"
    assert _line(text, "max_overshoot").split(None, 1)[1] == "n 1.5 m, e 0 m, psi 10 deg"
    assert "rad" not in text
    assert RESULT == before  # the values of summary.json are not touched


def test_replay_table_uses_the_same_units():
    text = format_metrics({**RESULT, "messages": {"/dp/odom": 10}})
    assert _line(text, "iae").endswith("psi 90 deg s") and "rad" not in text
