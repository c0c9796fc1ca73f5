"""The console's WebSocket: states pushed to every page, and the few ops a page may send back.

One task (:func:`pusher`) watches the backend's ``version()`` (and the console's counters)
every :data:`POLL_S` and, when it moved, builds and encodes the state once and offers it to
every connection, at most ``max_rate_hz`` a second. Each connection sends from a task of its
own and keeps only the latest state offered, so that a page that reads slowly gets the newest
state late rather than a growing backlog, and slows nobody else.

**No command is accepted here**: commands go over the authenticated HTTP API
(:mod:`dp_console.app`). A page may send ``{"op": "ping"}`` (answered ``{"type": "pong"}``)
and, on a bag, ``{"op": "seek", "t": s}``, ``{"op": "play"}`` or ``{"op": "pause"}``, which
change only what is shown. Anything else (not JSON, binary, an unknown op, a bad argument)
closes that connection with 1003, and a message over :data:`MAX_WS_MESSAGE` bytes with 1009
(aiohttp's own check); the server and the other connections go on. A connection from a page
of another site (its ``Origin`` not this server's) is refused (403) before the upgrade.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math

from aiohttp import WSCloseCode, WSMsgType, web

from dp_console import commands
from dp_console.backend import Backend, Outcome

LOG = logging.getLogger("dp_console")
#: The largest WebSocket message a client may send (B): the ops are a few dozen bytes.
MAX_WS_MESSAGE = 4096
#: How often the pusher looks at the backend's version (s): well under a frame, so that a new
#: odometry reaches the page within a few ms of the backend having it (the latency benchmark).
POLL_S = 0.005
#: A connection that cannot take a state within this long is closed (s).
SEND_TIMEOUT_S = 5.0


def jsonable(value):
    """``value`` with every non-finite float as None: JSON has no NaN, and the page's parser rejects it."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    return value


def dumps(value) -> str:
    return json.dumps(jsonable(value), allow_nan=False, separators=(",", ":"))


def foreign_origin(request: web.Request) -> str | None:
    """The request's ``Origin`` when it is present and not this server's own, else None."""
    origin = request.headers.get("Origin")
    if origin is None or origin.lower() == f"{request.scheme}://{request.host}".lower():
        return None
    return origin


def apply_playback(backend: Backend, command: commands.PlaybackCommand) -> str:
    if command.op == "seek":
        backend.seek(command.t)
        return f"showing t = {command.t:.3f} s"
    if command.op == "play":
        backend.play(command.rate)
        return f"playing at {command.rate:g}x"
    backend.pause()
    return "paused"


# ---------------------------------------------------------------- the WebSocket


class Client:
    """One WebSocket: the latest state offered, sent by a task of its own (a slow reader skips states)."""

    def __init__(self, ws: web.WebSocketResponse):
        self.ws = ws
        self.payload: str | None = None
        self.ready = asyncio.Event()
        #: The version key of the state last offered (see Console.key).
        self.key: tuple | None = None

    def offer(self, payload: str) -> None:
        self.payload = payload
        self.ready.set()

    async def run(self) -> None:
        while not self.ws.closed:
            await self.ready.wait()
            self.ready.clear()
            payload, self.payload = self.payload, None
            if payload is None:
                continue
            try:
                await asyncio.wait_for(self.ws.send_str(payload), SEND_TIMEOUT_S)
            except (ConnectionError, RuntimeError, asyncio.TimeoutError):
                await self.ws.close(code=WSCloseCode.GOING_AWAY, message=b"too slow")
                return


async def pusher(console) -> None:
    """Offer each client the state when the version moved since its last, at most ``max_rate_hz`` a second."""
    loop = asyncio.get_running_loop()
    interval = 1.0 / console.max_rate_hz
    last_sent = -math.inf
    while True:
        if not console.clients:
            console.wake.clear()
            await console.wake.wait()
        try:
            key = console.key()
            behind = [c for c in console.clients if c.key != key]
            if behind and loop.time() - last_sent >= interval:
                # The version is read before the state is built: a change in between is sent next time.
                payload = dumps({"type": "state", "state": console.state()})
                last_sent = loop.time()
                for client in behind:
                    client.key = key
                    client.offer(payload)
                behind = []
        except Exception:  # noqa: BLE001 - a backend's failure must not end the pushes for good
            LOG.exception("the backend's state could not be pushed; trying again in 1 s")
            await asyncio.sleep(1.0)
            continue
        await asyncio.sleep(max(POLL_S, interval - (loop.time() - last_sent)) if behind else POLL_S)


async def _close(ws: web.WebSocketResponse, code: int, why: str, request: web.Request) -> None:
    LOG.warning("websocket from %s closed (%d): %s", request.remote or "?", code, why)
    await ws.close(code=code, message=why.encode()[:120])


async def _ws_message(console, ws: web.WebSocketResponse, text: str, request: web.Request) -> bool:
    """Handle one client message; False when it closed the connection."""
    try:
        message = json.loads(text)
    except ValueError:
        await _close(ws, WSCloseCode.UNSUPPORTED_DATA, "not JSON", request)
        return False
    op = message.get("op") if isinstance(message, dict) else None
    if op == "ping" and len(message) == 1:
        await ws.send_str(dumps({"type": "pong"}))
        return True
    if op in commands.PLAYBACK_OPS and console.backend.mode == "bag":
        command = commands.parse_playback(message)
        if isinstance(command, Outcome):
            await _close(ws, WSCloseCode.UNSUPPORTED_DATA, command.reason, request)
            return False
        apply_playback(console.backend, command)
        return True
    await _close(ws, WSCloseCode.UNSUPPORTED_DATA, "unknown op (commands go over the HTTP API)", request)
    return False


def websocket_handler(console):
    """The handler of ``GET /ws`` for ``console`` (the app's :class:`dp_console.app.Console`)."""

    async def handler(request: web.Request) -> web.StreamResponse:
        return await _serve(console, request)

    return handler


async def _serve(console, request: web.Request) -> web.StreamResponse:
    origin = foreign_origin(request)
    if origin is not None:
        return console.refuse(request, 403, f"WebSockets from another site ({origin[:100]}) are not accepted")
    ws = web.WebSocketResponse(max_msg_size=MAX_WS_MESSAGE, heartbeat=30.0)
    await ws.prepare(request)
    client = Client(ws)
    client.key = console.key()  # before the state is built, as the pusher does
    client.offer(dumps({"type": "state", "state": console.state()}))
    console.clients.add(client)
    console.wake.set()
    sender = asyncio.create_task(client.run())
    try:
        async for msg in ws:
            if msg.type == WSMsgType.TEXT:
                if not await _ws_message(console, ws, msg.data, request):
                    break
            elif msg.type == WSMsgType.BINARY:
                await _close(ws, WSCloseCode.UNSUPPORTED_DATA, "binary messages are not accepted", request)
                break
            else:  # an error: aiohttp has closed it already (1009 for a message over MAX_WS_MESSAGE)
                LOG.warning("websocket from %s closed (%s): %s", request.remote or "?", ws.close_code, ws.exception())
                break
    finally:
        console.clients.discard(client)
        sender.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await sender
    return ws
