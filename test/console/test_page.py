"""The console's page in a browser (Debian's chromium through Playwright): it shows the state it is pushed,
checks the set-point form before sending, asks to confirm, and shows every command's outcome.

Skipped where no chromium is installed. The app is served from a thread of this process, on a fake backend
(live) or the tiny bag.
"""

from __future__ import annotations

import asyncio
import shutil
import socket
import threading
import time

import pytest
from aiohttp import web

from dp_console.backend import Outcome
from dp_console.bag import BagBackend

from .helpers import TOKEN, FakeBackend, app_for

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium on this machine")


class Served:
    """An app served on 127.0.0.1 from a thread and an event loop of its own (Playwright has the main thread's)."""

    def __init__(self, app):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        self.url = f"http://127.0.0.1:{self.port}/"
        self.loop = asyncio.new_event_loop()
        self.runner = web.AppRunner(app)
        ready = threading.Event()

        def serve():
            asyncio.set_event_loop(self.loop)
            self.loop.run_until_complete(self.runner.setup())
            self.loop.run_until_complete(web.TCPSite(self.runner, "127.0.0.1", self.port).start())
            ready.set()
            self.loop.run_forever()

        self.thread = threading.Thread(target=serve, daemon=True)
        self.thread.start()
        assert ready.wait(10)

    def call(self, fn):
        """Run ``fn()`` in the server's loop (the backend's state is changed there, as a backend's thread would)."""
        done = threading.Event()
        self.loop.call_soon_threadsafe(lambda: (fn(), done.set()))
        assert done.wait(5)

    def close(self):
        asyncio.run_coroutine_threadsafe(self.runner.cleanup(), self.loop).result(10)
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(5)


@pytest.fixture(scope="module")
def browser():
    playwright = pytest.importorskip("playwright.sync_api")
    with playwright.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield b
        b.close()


@pytest.fixture
def page(browser):
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    pg = context.new_page()
    pg.errors = []
    pg.on("pageerror", lambda exc: pg.errors.append(str(exc)))
    pg.on("console", lambda m: pg.errors.append(m.text) if m.type == "error" else None)
    yield pg
    context.close()


def _served(backend):
    return Served(app_for(backend))


def until(check, timeout: float = 10.0):
    """Poll ``check()`` from Python (Playwright's in-page polling of an expression string is an eval, which
    the page's CSP forbids; reading the DOM from here needs none)."""
    deadline = time.monotonic() + timeout
    while True:
        value = check()
        if value:
            return value
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


def text(page, selector: str) -> str:
    return page.text_content(selector) or ""


def attr(page, selector: str, name: str) -> str:
    return page.get_attribute(selector, name) or ""


def test_the_page_logs_in_from_the_fragment_and_shows_the_pose(page):
    backend = FakeBackend(pose=(1.5, -2.25, 0.5))
    backend.t = 12.3456
    srv = _served(backend)
    try:
        page.goto(f"{srv.url}#token={TOKEN}")
        until(lambda: text(page, "#pose-n") == "1.50")
        assert page.text_content("#pose-e") == "-2.25"
        assert page.text_content("#pose-heading") == "28.6"  # 0.5 rad
        assert page.text_content("#pose-t") == "12.346"
        assert page.text_content("#mode") == "live"
        until(lambda: attr(page, "#session", "data-logged-in") == "true")
        assert "token" not in page.url  # taken out of the address bar
        srv.call(lambda: backend.set_pose(7.0, 8.0, 0.0, t=13.0))
        until(lambda: text(page, "#pose-n") == "7.00")
        renders = page.evaluate("window.dpConsole.renders")
        assert len(renders) >= 2 and renders[-1]["t"] == 13.0
        assert all(r["shown_wall_ms"] > 0 and "stamp_wall_ms" in r for r in renders)
        assert page.evaluate("window.dpConsole.lastState.t") == 13.0
        assert page.evaluate("window.dpConsole.lastRender.t") == 13.0
        assert page.locator('[data-thruster="bow"]').count() == 1
        assert page.errors == []
    finally:
        srv.close()


def test_setpoint_form_checks_before_sending_and_shows_the_outcome(page):
    backend = FakeBackend(pose=(0.0, 0.0, 0.0), outcome=Outcome(True, "goal accepted"))
    srv = _served(backend)
    try:
        page.goto(srv.url)
        until(lambda: page.evaluate("window.dpConsole.renders.length") > 0)
        page.fill("#token", TOKEN)
        page.click("#login")
        until(lambda: attr(page, "#session", "data-logged-in") == "true")
        for n, e, heading, words in (
            ("NaN", "1", "0", "not a number"),
            ("", "1", "0", "empty"),
            ("1", "2e5", "0", "out of range"),
            ("1", "2", "400", "out of range"),
        ):
            page.fill("#sp-n", n)
            page.fill("#sp-e", e)
            page.fill("#sp-heading", heading)
            page.click("#sp-send")
            assert page.get_attribute("#outcome", "data-ok") == "false"
            assert words in page.text_content("#outcome"), page.text_content("#outcome")
        assert backend.calls == []
        page.fill("#sp-n", "3")
        page.fill("#sp-e", "-4")
        page.fill("#sp-heading", "90")
        page.click("#sp-send")
        until(lambda: attr(page, "#outcome", "data-ok") == "true")
        assert "goal accepted" in page.text_content("#outcome")
        assert backend.calls[0][:3] == ("goto", 3.0, -4.0)
        backend.outcome = Outcome(False, "outside the geofence of the controller")
        page.click("#hold")
        until(lambda: attr(page, "#outcome", "data-ok") == "false")
        assert "outside the geofence of the controller" in page.text_content("#outcome")
        assert backend.calls[-1] == ("hold",)
        # Beyond max move: the server's 422 and its reason.
        page.fill("#sp-n", "500")
        page.click("#sp-send")
        until(lambda: "422" in text(page, "#outcome"))
        assert "max move" in page.text_content("#outcome")
        assert len(backend.calls) == 2
    finally:
        srv.close()


def test_thruster_plan_click_and_alarm_need_confirmation_or_a_click(page):
    backend = FakeBackend(pose=(0.0, 0.0, 0.0))
    backend.alarms.update("allocator: thruster stern", 2, "failed", 3.0)
    srv = _served(backend)
    try:
        page.goto(f"{srv.url}#token={TOKEN}")
        until(lambda: attr(page, "#session", "data-logged-in") == "true")
        page.click('[data-thruster="bow"] button')
        assert page.is_visible("#confirm") and "bow" in page.text_content("#confirm-text")
        page.click("#cancel")
        assert not page.is_visible("#confirm") and backend.calls == []
        page.click('[data-thruster="bow"] button')
        page.click("#confirm")
        until(lambda: attr(page, "#outcome", "data-ok") == "true")
        assert backend.calls == [("set_in_service", "bow", False)]
        # A click on the plan proposes a set-point there; it is sent only once confirmed.
        page.click("#plan", position={"x": 400, "y": 150})
        assert page.is_visible("#confirm") and "Move to" in page.text_content("#confirm-text")
        assert page.locator("#plan .proposal").count() == 1
        assert len(backend.calls) == 1
        page.click("#confirm")
        until(lambda: "move to" in text(page, "#outcome") and "sending" not in text(page, "#outcome"))
        kind, n, e, _psi = backend.calls[-1]
        assert kind == "goto" and n > 0 and e > 0  # up and to the right of the centre: north-east
        # The alarm, highlighted until acknowledged.
        alarm = page.locator('.alarm[data-level="ERROR"][data-acknowledged="false"]')
        assert alarm.count() == 1
        alarm.locator("button.ack").click()
        page.wait_for_selector('.alarm[data-acknowledged="true"]')
        assert backend.alarms.list()[0]["acknowledged"]
        assert page.errors == []
    finally:
        srv.close()


def test_an_expired_session_asks_for_the_token_again(page):
    backend = FakeBackend()
    srv = Served(app_for(backend, session_ttl_s=0.5))
    try:
        page.goto(f"{srv.url}#token={TOKEN}")
        until(lambda: attr(page, "#session", "data-logged-in") == "true")
        page.wait_for_timeout(700)
        page.click("#hold")
        until(lambda: attr(page, "#session", "data-attention") == "true")
        assert "expired" in page.text_content("#session") and "401" in page.text_content("#outcome")
        assert backend.calls == []
    finally:
        srv.close()


def test_a_bag_plays_in_the_page(page, tiny_bag):
    srv = _served(BagBackend(tiny_bag))
    try:
        page.goto(srv.url)
        until(lambda: text(page, "#mode") == "bag")
        assert page.is_visible("#slider") and page.text_content("#pose-t") == "0.000"
        page.click("#play")
        until(lambda: float(text(page, "#pose-t")) >= 0.5)
        page.click("#pause")
        until(lambda: page.is_enabled("#play"))
        t = float(page.text_content("#pose-t"))
        assert float(page.text_content("#pose-n")) == pytest.approx(2 * t, abs=0.01)
        assert page.locator('[data-thruster="stern"]').count() == 1
        assert page.errors == []
    finally:
        srv.close()
