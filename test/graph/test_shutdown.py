"""No process outlives dp-run: a crashed node, SIGTERM, Ctrl-C."""

from __future__ import annotations

import os
import signal

import pytest

from .helpers import alive, children_of, dp_run, wait_until, write_scenario

LONG = dict(duration=600.0, setpoints=[{"t": 0.0, "n": 3.0, "e": 3.0, "psi_deg": 30.0}])


def _graph_running(run, tmp_path):
    """Wait for all six node processes and for the run to be stepping (the bag growing)."""
    wait_until(lambda: len(children_of(run.pid)) == 6 or run.poll() is not None, 60, "six node processes")
    assert run.poll() is None
    mcap = tmp_path / "out" / "bag" / "bag.mcap"
    wait_until(lambda: mcap.exists() and mcap.stat().st_size > 0 or run.poll() is not None, 60, "the run to step")
    return children_of(run.pid)


def _cmdline(pid):
    with open(f"/proc/{pid}/cmdline", "rb") as f:
        return f.read().replace(b"\0", b" ").decode()


def test_killed_node_fails_the_run_and_leaves_nothing(tmp_path, procs, domain_id):
    scenario = write_scenario(tmp_path / "long.yaml", **LONG)
    run = dp_run(procs, scenario, tmp_path / "out", domain_id)
    nodes = _graph_running(run, tmp_path)
    allocator = next(p for p in nodes if "dp_control.allocator" in _cmdline(p))
    os.kill(allocator, signal.SIGKILL)
    _, stderr = run.communicate(timeout=60)
    assert run.returncode not in (0, None)
    assert "node 'allocator' exited with code -9" in stderr
    assert "last output lines" in stderr
    assert not [p for p in nodes if alive(p)], "node processes outlived dp-run"


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_stops_every_node(tmp_path, procs, domain_id, sig):
    scenario = write_scenario(tmp_path / "long.yaml", **LONG)
    run = dp_run(procs, scenario, tmp_path / "out", domain_id)
    nodes = _graph_running(run, tmp_path)
    run.send_signal(sig)
    _, stderr = run.communicate(timeout=60)
    assert run.returncode == 130, stderr
    assert "interrupted" in stderr
    assert not [p for p in nodes if alive(p)], "node processes outlived dp-run"
