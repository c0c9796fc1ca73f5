"""Checking commands before anything is sent (dp_console.commands): pure functions, no server."""

from __future__ import annotations

import math

import pytest

from dp_console.backend import Outcome
from dp_console.commands import (
    MAX_COORDINATE_M,
    SetpointCommand,
    check_geofence,
    check_move,
    parse_ack,
    parse_hold,
    parse_playback,
    parse_setpoint,
    parse_thruster,
)


class Box:
    """A geofence as dp_core.geofence.Geofence is to the console: ``reason_outside(n, e)``."""

    def __init__(self, half: float):
        self.half = half

    def reason_outside(self, n: float, e: float) -> str | None:
        if abs(n) <= self.half and abs(e) <= self.half:
            return None
        return f"outside the geofence: ({n:g}, {e:g}) beyond the {2 * self.half:g} m box"


def test_a_good_setpoint_is_parsed_to_si_units():
    sp = parse_setpoint({"n": 10, "e": -2.5, "heading_deg": 90})
    assert sp == SetpointCommand(10.0, -2.5, math.pi / 2)
    assert parse_setpoint({"n": MAX_COORDINATE_M, "e": -MAX_COORDINATE_M, "heading_deg": -360}).psi == -2 * math.pi


@pytest.mark.parametrize(
    "body, field, words",
    [
        ({"n": math.nan, "e": 0, "heading_deg": 0}, "n", "finite"),
        ({"n": 0, "e": math.inf, "heading_deg": 0}, "e", "finite"),
        ({"n": 0, "e": 0, "heading_deg": -math.inf}, "heading_deg", "finite"),
        ({"n": 10**400, "e": 0, "heading_deg": 0}, "n", "finite"),
        ({"n": 1e5 + 1, "e": 0, "heading_deg": 0}, "n", "out of range"),
        ({"n": 0, "e": -2e5, "heading_deg": 0}, "e", "out of range"),
        ({"n": 0, "e": 0, "heading_deg": 360.5}, "heading_deg", "out of range"),
        ({"n": "10", "e": 0, "heading_deg": 0}, "n", "must be a number"),
        ({"n": True, "e": 0, "heading_deg": 0}, "n", "must be a number"),
        ({"n": None, "e": 0, "heading_deg": 0}, "n", "must be a number"),
        ({"n": [1], "e": 0, "heading_deg": 0}, "n", "must be a number"),
        ({"e": 0, "heading_deg": 0}, "n", "missing"),
        ({"n": 0, "e": 0}, "heading_deg", "missing"),
        ({"n": 0, "e": 0, "heading_deg": 0, "psi": 1}, "psi", "unknown"),
    ],
)
def test_a_bad_setpoint_is_refused_naming_the_field(body, field, words):
    out = parse_setpoint(body)
    assert isinstance(out, Outcome) and not out.ok
    assert field in out.reason and words in out.reason, out.reason


@pytest.mark.parametrize("body", [None, [], "n=1", 3])
def test_a_setpoint_body_must_be_an_object(body):
    out = parse_setpoint(body)
    assert isinstance(out, Outcome) and "JSON object" in out.reason


def test_the_move_is_checked_against_max_move_from_the_current_pose():
    near = SetpointCommand(30.0, 40.0, 0.0)  # 50 m from the origin
    assert check_move(near, (0.0, 0.0, 1.0), 50.0).ok
    far = check_move(near, (0.0, 0.0, 1.0), 49.9)
    assert not far.ok and "50.0 m" in far.reason and "max move" in far.reason and "49.9" in far.reason
    assert check_move(near, (30.0, 39.0, 0.0), 1.0).ok  # from where the vessel is, not the origin
    unknown = check_move(near, None, 50.0)
    assert not unknown.ok and "no current pose" in unknown.reason
    assert not check_move(near, (math.nan, 0.0, 0.0), 50.0).ok


def test_the_geofence_is_asked_and_its_reason_given():
    fence = Box(20.0)
    assert check_geofence(SetpointCommand(19.0, -19.0, 0.0), fence).ok
    out = check_geofence(SetpointCommand(25.0, 0.0, 0.0), fence)
    assert not out.ok and "outside the geofence" in out.reason and "25" in out.reason
    assert check_geofence(SetpointCommand(1e4, 0.0, 0.0), None).ok


def test_the_real_geofence_fits(tmp_path):
    geofence = pytest.importorskip("dp_core.geofence")
    fence = geofence.Geofence(((-10.0, -10.0), (-10.0, 10.0), (10.0, 10.0), (10.0, -10.0)))
    assert check_geofence(SetpointCommand(0.0, 0.0, 0.0), fence).ok
    assert not check_geofence(SetpointCommand(11.0, 0.0, 0.0), fence).ok


def test_thruster_command():
    names = ["bow", "stern"]
    assert parse_thruster({"name": "bow", "in_service": False}, names).in_service is False
    for body, field, words in [
        ({"name": "mast", "in_service": False}, "name", "no thruster 'mast'"),
        ({"name": 3, "in_service": False}, "name", "must be a string"),
        ({"name": "bow", "in_service": 0}, "in_service", "true or false"),
        ({"name": "bow", "in_service": "false"}, "in_service", "true or false"),
        ({"name": "bow"}, "in_service", "missing"),
        ({"name": "bow", "in_service": True, "force": 1}, "force", "unknown"),
    ]:
        out = parse_thruster(body, names)
        assert isinstance(out, Outcome) and field in out.reason and words in out.reason, out.reason


def test_hold_ack_and_playback_bodies():
    assert parse_hold({}) is None and parse_hold(None) is None
    assert "unknown" in parse_hold({"n": 1}).reason
    assert parse_ack({"id": 7}) == 7
    for body in ({"id": "7"}, {"id": True}, {"id": 1.5}, {}):
        assert isinstance(parse_ack(body), Outcome)
    assert parse_playback({"op": "seek", "t": 3.5}).t == 3.5
    assert parse_playback({"op": "play", "rate": 4}).rate == 4.0
    assert parse_playback({"op": "pause"}).op == "pause"
    for body in (
        {"op": "seek"},
        {"op": "seek", "t": math.nan},
        {"op": "seek", "t": "1"},
        {"op": "play", "rate": 0},
        {"op": "play", "rate": 1000},
        {"op": "pause", "t": 1},
        {"op": "pause", "rate": 2},
        {"op": "rewind"},
        {"t": 1},
    ):
        assert isinstance(parse_playback(body), Outcome), body
