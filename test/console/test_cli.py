"""``dp-console`` (dp_console.cli): bad input is exit 2 naming the flag, before anything starts; a run on a bag
serves, prints its token and URL, and ends cleanly on SIGTERM."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from dp_console.cli import main

REPO = Path(__file__).resolve().parents[2]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _fails(capsys, argv, flag: str) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert flag in err, err
    return err


def test_port_in_use_is_exit_2_naming_port(capsys, tiny_bag):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        err = _fails(capsys, ["--bag", str(tiny_bag), "--port", str(port)], "--port")
    assert "in use" in err


def test_bind_address_not_on_this_machine_is_exit_2_naming_bind(capsys, tiny_bag):
    err = _fails(capsys, ["--bag", str(tiny_bag), "--bind", "10.255.255.1", "--port", str(_free_port())], "--bind")
    assert "10.255.255.1" in err
    _fails(capsys, ["--bag", str(tiny_bag), "--bind", "no-such-host.invalid"], "--bind")


def test_token_file_readable_by_others_is_exit_2_naming_token_file(capsys, tmp_path, tiny_bag):
    token = tmp_path / "token"
    token.write_text("secret\n")
    os.chmod(token, 0o644)
    err = _fails(capsys, ["--bag", str(tiny_bag), "--token-file", str(token)], "--token-file")
    assert str(token) in err and "0644" in err
    _fails(capsys, ["--bag", str(tiny_bag), "--token-file", str(tmp_path / "missing")], "--token-file")


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["--port", "0"], "--port"),
        (["--port", "65536"], "--port"),
        (["--port", "http"], "--port"),
        (["--session-ttl", "0"], "--session-ttl"),
        (["--session-ttl", "nan"], "--session-ttl"),
        (["--max-move", "-5"], "--max-move"),
        (["--max-rate", "0"], "--max-rate"),
        (["--trail-minutes", "-1"], "--trail-minutes"),
        (["--namespace", "1bad"], "--namespace"),
        (["--scenario", "/nonexistent/scenario.yaml"], "--scenario"),
    ],
)
def test_bad_values_are_exit_2_naming_the_flag(capsys, tiny_bag, argv, flag):
    _fails(capsys, ["--bag", str(tiny_bag), *argv], flag)


def test_a_bag_with_a_namespace_or_not_a_bag_is_exit_2(capsys, tmp_path, tiny_bag):
    _fails(capsys, ["--bag", str(tiny_bag), "--namespace", "v1"], "--namespace")
    _fails(capsys, ["--bag", str(tmp_path / "none"), "--port", str(_free_port())], "--bag")
    (tmp_path / "empty").mkdir()
    _fails(capsys, ["--bag", str(tmp_path / "empty"), "--port", str(_free_port())], "--bag")


def test_serving_a_bag_then_sigterm(tiny_bag):
    port = _free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "dp_console.cli", "--bag", str(tiny_bag), "--port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    try:
        lines = []
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line.strip())
            if line.startswith("dp-console: serving"):
                break
        assert lines and lines[-1] == f"dp-console: serving http://127.0.0.1:{port}/ (bag {tiny_bag})", lines
        token = lines[0].removeprefix("token: ")
        assert lines[0].startswith("token: ") and len(token) >= 43
        assert lines[1] == f"http://127.0.0.1:{port}/#token={token}"
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/state", timeout=10) as res:
            assert json.load(res)["mode"] == "bag"
        request = urllib.request.Request(
            f"http://127.0.0.1:{port}/api/session", method="POST", headers={"Authorization": f"Bearer {token}"}
        )
        with urllib.request.urlopen(request, timeout=10) as res:
            assert json.load(res)["ok"] is True
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=15) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()
