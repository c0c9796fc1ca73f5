"""The console's WebSocket (dp_console.push): states pushed on change at a bounded rate, and a bad frame
closes only its own connection."""

from __future__ import annotations

import asyncio
import json

import aiohttp
from aiohttp import WSMsgType

from .helpers import FakeBackend, app_for, with_client


async def _next_state(ws, timeout: float = 2.0) -> dict:
    msg = await ws.receive(timeout=timeout)
    assert msg.type == WSMsgType.TEXT, msg
    data = json.loads(msg.data)
    assert data["type"] == "state"
    return data["state"]


def test_a_connection_gets_the_state_and_each_change():
    backend = FakeBackend(pose=(1.0, 2.0, 0.0))

    async def test(client):
        async with client.ws_connect("/ws") as ws:
            first = await _next_state(ws)
            assert first["pose"]["n"] == 1.0 and "console" in first and first["nan_field"] is None
            backend.set_pose(5.0, 6.0, 0.0, t=1.25)
            second = await _next_state(ws)
            assert second["pose"]["n"] == 5.0 and second["t"] == 1.25
            await ws.send_str(json.dumps({"op": "ping"}))
            msg = await ws.receive(timeout=2.0)
            assert json.loads(msg.data) == {"type": "pong"}
            # Nothing changed: nothing more is pushed.
            try:
                extra = await ws.receive(timeout=0.3)
            except asyncio.TimeoutError:
                extra = None
            assert extra is None, extra

    with_client(app_for(backend), test)


def test_pushes_are_bounded_by_max_rate():
    backend = FakeBackend()

    async def test(client):
        async with client.ws_connect("/ws") as ws:
            await _next_state(ws)
            received = 0
            loop = asyncio.get_running_loop()
            end = loop.time() + 1.0
            last_t = None
            while loop.time() < end:
                backend.set_pose(0.0, 0.0, 0.0, t=loop.time())  # a change every ~2 ms, 500 a second
                try:
                    msg = await ws.receive(timeout=0.002)
                except asyncio.TimeoutError:
                    continue
                received += 1
                last_t = json.loads(msg.data)["state"]["t"]
            assert 3 <= received <= 11, received  # at most 10 Hz for 1 s (both ends of it)
            assert last_t is not None

    with_client(app_for(backend, max_rate_hz=10), test)


def test_a_malformed_frame_closes_that_connection_only():
    backend = FakeBackend()

    async def test(client):
        async with client.ws_connect("/ws") as keeper:
            await _next_state(keeper)
            for frame, code in (
                ("not json", 1003),
                (json.dumps({"op": "launch"}), 1003),
                (json.dumps(["ping"]), 1003),
                (json.dumps({"op": "setpoint", "n": 1, "e": 1, "heading_deg": 0}), 1003),
                (json.dumps({"op": "seek", "t": 1.0}), 1003),  # a live graph has no playback
                (b"\x00\x01binary", 1003),
                (json.dumps({"op": "ping", "pad": "x" * 5000}), 1009),
            ):
                async with client.ws_connect("/ws") as ws:
                    await _next_state(ws)
                    if isinstance(frame, bytes):
                        await ws.send_bytes(frame)
                    else:
                        await ws.send_str(frame)
                    msg = await ws.receive(timeout=2.0)
                    assert msg.type in (WSMsgType.CLOSE, WSMsgType.CLOSED, WSMsgType.CLOSING), (frame, msg)
                    assert ws.close_code == code, (frame, ws.close_code)
            # The first connection and a new one still work.
            await keeper.send_str(json.dumps({"op": "ping"}))
            assert json.loads((await keeper.receive(timeout=2.0)).data) == {"type": "pong"}
            async with client.ws_connect("/ws") as second:
                assert (await _next_state(second))["mode"] == "live"
                backend.set_pose(9.0, 0.0, 0.0, t=3.0)
                assert (await _next_state(second))["pose"]["n"] == 9.0
                assert (await _next_state(keeper))["pose"]["n"] == 9.0

    with_client(app_for(backend), test)
    assert backend.calls == []


def test_a_websocket_from_another_site_is_refused():
    async def test(client):
        try:
            await client.ws_connect("/ws", headers={"Origin": "http://evil.example"})
        except aiohttp.WSServerHandshakeError as exc:
            assert exc.status == 403
        else:
            raise AssertionError("the handshake from another site was accepted")

    with_client(app_for(FakeBackend()), test)
