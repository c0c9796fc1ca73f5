"""The ``console`` section of bench/run_bench.py: the operator console, measured in the browser.

A real-time graph of the paper's vessel at 20 Hz (its odometry at 20 Hz), ``dp-console`` on it at
its default 20 Hz push, and headless Chromium (Debian's, driven by Playwright) showing the page:

- ``console_update_latency_ms`` (median) and ``console_update_latency_ms_p95``: from an odometry
  message (its stamp: the simulator's wall clock when it published) to the page having drawn the
  state that carries it (``window.dpConsole.renders``: the wall clock in the browser after the
  DOM update, inside ``requestAnimationFrame``). One machine, one clock. Each pushed state
  carries the latest odometry, so at 20 Hz of both the figure includes up to one push period of
  waiting; the target is p95 <= 150 ms;
- ``console_renders_per_s``: the states the page drew per second;
- ``console_cpu_frac``: the console process's CPU time over the window, per wall-clock second
  (1.0 = one core), at 20 Hz with one browser attached.

Without Chromium the section records why and no figures.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import yaml
from procfs import cpu_seconds

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
CHROMIUM = os.environ.get("DP_CHROMIUM", "/usr/bin/chromium")
#: run_bench.DOMAINS['console'] (not imported: run_bench imports this module).
DOMAIN = 61
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]  # fmt: skip


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"no {what} within {timeout:g} s")
        time.sleep(0.1)


def _state(url: str) -> dict | None:
    try:
        with urllib.request.urlopen(url + "/api/state", timeout=5) as reply:
            return json.load(reply)
    except (OSError, ValueError):
        return None


def _stop(popen: subprocess.Popen) -> None:
    if popen.poll() is None:
        popen.send_signal(signal.SIGINT)
    try:
        popen.wait(timeout=20)
    except subprocess.TimeoutExpired:
        popen.kill()
        popen.wait()


def run(res: dict, quick: bool) -> None:
    if not os.access(CHROMIUM, os.X_OK):
        res["console_skipped"] = f"no Chromium at {CHROMIUM}"
        return
    from playwright.sync_api import sync_playwright

    window = 20.0 if quick else 60.0
    work = Path(tempfile.mkdtemp(prefix="dp-console-bench-"))
    scenario = work / "console-bench.yaml"
    scenario.write_text(
        yaml.safe_dump(
            {
                "name": "console-bench",
                "duration": 3600.0,
                "control_rate": 20.0,
                "sim_substeps": 10,
                "anti_windup": True,
                "current": {"speed": 0.3, "direction_deg": 30.0},
                "initial": {"n": 0.0, "e": 0.0, "psi_deg": 0.0},
                "setpoints": [{"t": 0.0, "n": 0.0, "e": 0.0, "psi_deg": 0.0}],
                "vehicle": str(ROOT / "config" / "vehicle.yaml"),
                "controller": str(ROOT / "config" / "controller.yaml"),
            }
        )
    )
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    port = _free_port()
    url = f"http://127.0.0.1:{port}"
    procs = []
    try:
        procs.append(subprocess.Popen(
            [BIN / "dp-run", scenario, "--realtime", "--out", work / "run", "--domain-id", str(DOMAIN),
             "--no-progress", "--viz-rate", "0"], env=env, stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        ))  # fmt: skip
        console = subprocess.Popen(
            [BIN / "dp-console", "--port", str(port), "--scenario", str(scenario), "--max-rate", "20"],
            env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
        procs.append(console)
        _wait(lambda: (_state(url) or {}).get("pose") is not None, 120.0, "pose on the console")
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(url + "/")
            page.wait_for_function("() => window.dpConsole && window.dpConsole.renders.length > 20")
            page.evaluate("() => { window.dpConsole.renders.length = 0; }")
            cpu0, wall0 = cpu_seconds(console.pid), time.monotonic()
            time.sleep(window)
            cpu1, wall1 = cpu_seconds(console.pid), time.monotonic()
            renders = page.evaluate("() => window.dpConsole.renders.slice()")
            browser.close()
        latencies = sorted(
            r["shown_wall_ms"] - r["stamp_wall_ms"] for r in renders if r.get("stamp_wall_ms") is not None
        )
        res["console_update_latency_ms"] = round(statistics.median(latencies), 1)
        res["console_update_latency_ms_p95"] = round(latencies[int(0.95 * (len(latencies) - 1))], 1)
        res["console_renders_per_s"] = round(len(renders) / (wall1 - wall0), 2)
        res["console_cpu_frac"] = round((cpu1 - cpu0) / (wall1 - wall0), 3)
        res["console_window_s"] = window
        res["console_rate_hz"] = 20.0
    finally:
        for popen in reversed(procs):
            _stop(popen)
        shutil.rmtree(work, ignore_errors=True)
