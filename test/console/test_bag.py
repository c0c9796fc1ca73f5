"""The console on a recorded run (dp_console.bag.BagBackend): states follow the odometry, seek and play move
them, the alarms replay, and a bag cannot be commanded."""

from __future__ import annotations

import asyncio
import json
import math

import pytest

from dp_analysis.bag import BagError
from dp_console.backend import BAG_REFUSAL
from dp_console.bag import BagBackend

from .helpers import BAG_RATE, BAG_STEPS, TOKEN, app_for, bag_eta, bearer, post, with_client


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def _close(state_pose, eta):
    n, e, psi = eta
    return (
        math.isclose(state_pose["n"], n, abs_tol=1e-9)
        and math.isclose(state_pose["e"], e, abs_tol=1e-9)
        and math.isclose(state_pose["heading_deg"], math.degrees(psi), abs_tol=1e-6)
    )


def test_states_follow_the_odometry(tiny_bag):
    bag = BagBackend(tiny_bag)
    assert bag.mode == "bag" and bag.span() == (0.0, BAG_STEPS / BAG_RATE)
    assert bag.thruster_names() == ["bow", "stern"]
    for t in (0.0, 0.05, 0.3, 1.0, 1.26, 2.99, 4.0, 99.0, -5.0):
        bag.seek(t)
        state = bag.state()
        shown = min(max(0.0, math.floor(round(t * BAG_RATE, 6)) / BAG_RATE), BAG_STEPS / BAG_RATE)
        assert math.isclose(state["t"], shown, abs_tol=1e-9), (t, state["t"])
        assert _close(state["pose"], bag_eta(shown)), (t, state["pose"])
        assert state["pose"]["u"] == 2.0 and state["pose"]["v"] == -1.0
        assert math.isclose(state["playback"]["t"], min(max(t, 0.0), 4.0))
        assert bag.current_pose() == pytest.approx(bag_eta(shown))
        json.dumps(state, allow_nan=False)  # JSON-able as it is


def test_a_seek_moves_the_shown_pose_and_the_version(tiny_bag):
    bag = BagBackend(tiny_bag)
    v0 = bag.version()
    assert bag.version() == v0  # nothing changed
    before = bag.state()["pose"]
    bag.seek(2.0)
    assert bag.version() > v0
    after = bag.state()["pose"]
    assert after["n"] == pytest.approx(4.0) and after["e"] == pytest.approx(-2.0) and after != before
    trail = bag.state()["trail"]
    assert trail[0] == [0.0, 0.0, 0.0] and trail[-1] == pytest.approx([2.0, 4.0, -2.0]) and len(trail) == 21


def test_the_rest_of_the_state_is_what_was_recorded_then(tiny_bag):
    bag = BagBackend(tiny_bag)
    bag.seek(0.2)
    s = bag.state()
    assert s["setpoint"] == {"n": 0.0, "e": 0.0, "heading_deg": 0.0}
    assert s["reference"]["n"] == pytest.approx(0.4 + 0.5)
    assert s["allocation"]["alpha"] == pytest.approx(0.98) and s["allocation"]["method"] == "scaled"
    assert s["allocation"]["tau_uc"] == [100.0, 0.0, 5.0] and s["allocation"]["tau_d"][0] == pytest.approx(98.0)
    bow, stern = s["thrusters"]
    assert bow["demand_n"] == pytest.approx(4.0) and bow["output_n"] == pytest.approx(4.0)
    assert bow["lower_n"] == -100.0 and bow["upper_n"] == 100.0 and bow["utilisation"] == pytest.approx(0.04)
    assert stern["demand_n"] == pytest.approx(-2.0) and stern["utilisation"] == pytest.approx(0.04)  # |d|/|lower|
    assert all(t["healthy"] and t["in_service"] and t["angle_deg"] is None for t in s["thrusters"])
    assert s["vessel"]["name"] == "tiny" and s["vessel"]["length_m"] > 2.0
    assert s["environment"]["current"] == {"speed_mps": 0.5, "toward_deg": 90.0}
    assert s["detector"] is None and s["goal"] is None and s["stamp_wall_ms"] is None
    bag.seek(1.5)
    s = bag.state()
    assert s["setpoint"] == pytest.approx({"n": 8.0, "e": -4.0, "heading_deg": math.degrees(0.4)})
    bow, stern = s["thrusters"]
    assert not stern["healthy"] and not stern["in_service"] and stern["effectiveness"] == 0.0
    assert bow["healthy"] and bow["in_service"]
    assert s["allocation"]["saturated"] is False
    bag.seek(3.0)
    assert bag.state()["allocation"]["saturated"] is True


def test_alarms_replay_up_to_the_time_shown(tiny_bag):
    bag = BagBackend(tiny_bag)

    def alarms_at(t):
        bag.seek(t)
        return {(a["name"], a["level"], a["active"], a["acknowledged"]) for a in bag.state()["alarms"]}

    assert alarms_at(0.1) == set()
    assert alarms_at(0.4) == {("sim: clock", "WARN", True, False)}
    assert alarms_at(0.55) == {("sim: clock", "WARN", True, False), ("allocator: thruster stern", "ERROR", True, False)}
    assert alarms_at(0.7) == {("allocator: thruster stern", "ERROR", True, False)}  # the WARN cleared: gone
    assert alarms_at(2.0) == {("allocator: thruster stern", "ERROR", False, False)}  # cleared, not acknowledged
    error_id = bag.state()["alarms"][0]["id"]
    assert bag.alarms.acknowledge(error_id).ok
    assert bag.state()["alarms"] == []
    # Back in time: the ERROR is active again, and the operator's acknowledgement is kept.
    assert alarms_at(0.55) == {("sim: clock", "WARN", True, False), ("allocator: thruster stern", "ERROR", True, True)}
    assert alarms_at(3.0) == set()
    assert alarms_at(0.0) == set()


def test_playback_follows_its_clock(tiny_bag):
    clock = Clock()
    bag = BagBackend(tiny_bag, clock=clock)
    assert bag.state()["playback"] == {"t0": 0.0, "t1": 4.0, "t": 0.0, "playing": False, "rate": 1.0}
    bag.play(2.0)
    v = bag.version()
    clock.t += 0.5
    assert bag.version() > v
    s = bag.state()
    assert s["playback"]["playing"] and s["playback"]["t"] == pytest.approx(1.0) and s["t"] == pytest.approx(1.0)
    bag.pause()
    clock.t += 10
    assert bag.state()["playback"]["t"] == pytest.approx(1.0) and not bag.state()["playback"]["playing"]
    bag.play()
    clock.t += 10  # past the end: stops there
    s = bag.state()
    assert s["playback"]["t"] == 4.0 and not s["playback"]["playing"] and s["t"] == 4.0
    bag.play()  # at the end, play starts again from the start
    clock.t += 0.25
    assert bag.state()["t"] == pytest.approx(0.2)
    with pytest.raises(ValueError):
        bag.play(0.0)
    with pytest.raises(ValueError):
        bag.seek(math.nan)


def test_a_bag_cannot_be_commanded(tiny_bag):
    bag = BagBackend(tiny_bag)
    for outcome in (
        asyncio.run(bag.goto(1.0, 2.0, 0.0)),
        asyncio.run(bag.hold()),
        asyncio.run(bag.set_in_service("bow", False)),
    ):
        assert not outcome.ok and outcome.reason == BAG_REFUSAL


def test_not_a_bag_is_refused(tmp_path):
    with pytest.raises(BagError, match="not a bag"):
        BagBackend(tmp_path / "nothing")


def test_the_app_on_a_bag(tiny_bag):
    bag = BagBackend(tiny_bag)

    async def test(client):
        state = await (await client.get("/api/state")).json()
        assert state["mode"] == "bag" and state["playback"]["t1"] == 4.0
        status, answer = await post(client, "/api/setpoint", {"n": 0, "e": 0, "heading_deg": 0}, bearer(TOKEN))
        assert status == 409 and answer["reason"] == BAG_REFUSAL
        status, answer = await post(client, "/api/playback", {"op": "seek", "t": 2.0})
        assert status == 200 and answer["ok"] and answer["playback"]["t"] == 2.0
        state = await (await client.get("/api/state")).json()
        assert state["pose"]["n"] == pytest.approx(4.0)
        status, answer = await post(client, "/api/playback", {"op": "seek", "t": "later"})
        assert status == 400 and "t: must be a number" in answer["reason"]
        async with client.ws_connect("/ws") as ws:
            first = json.loads((await ws.receive(timeout=2)).data)["state"]
            assert first["t"] == pytest.approx(2.0)
            await ws.send_str(json.dumps({"op": "seek", "t": 3.0}))
            pushed = json.loads((await ws.receive(timeout=2)).data)["state"]
            assert pushed["t"] == pytest.approx(3.0) and pushed["pose"]["n"] == pytest.approx(6.0)
            await ws.send_str(json.dumps({"op": "seek", "t": "x"}))
            await ws.receive(timeout=2)
            assert ws.close_code == 1003

    with_client(app_for(bag), test)
