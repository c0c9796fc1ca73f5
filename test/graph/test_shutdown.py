"""No process outlives dp-run: a crashed node, SIGTERM, Ctrl-C."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from dp_bringup.graph_spec import nodes_for
from dp_core.config import load_scenario

from .helpers import alive, children_of, dp_run, wait_until, write_scenario

LONG = dict(duration=600.0, setpoints=[{"t": 0.0, "n": 3.0, "e": 3.0, "psi_deg": 30.0}])


def _module(pid) -> str | None:
    """The module a child runs (``python -m MODULE ...``), or None for anything else."""
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            argv = f.read().decode(errors="replace").split("\0")
    except OSError:
        return None
    return argv[argv.index("-m") + 1] if "-m" in argv[:-1] else None


def _graph_running(run, tmp_path, scenario):
    """Wait for the graph's node processes and for the run to be stepping; return their PIDs.

    The expected processes come from the graph spec, dp-run's own ``nodes_for``: one
    process per node module of this scenario, no more (no spare, no visualizer in lock-step).
    """
    expected = sorted(nodes_for(load_scenario(scenario)).values())

    def modules():
        return sorted(m for m in map(_module, children_of(run.pid)) if m is not None)

    wait_until(lambda: set(expected) <= set(modules()) or run.poll() is not None, 60, f"the node processes {expected}")
    assert run.poll() is None
    mcap = tmp_path / "out" / "bag" / "bag.mcap"
    wait_until(lambda: mcap.exists() and mcap.stat().st_size > 0 or run.poll() is not None, 60, "the run to step")
    nodes = children_of(run.pid)
    assert sorted(map(_module, nodes)) == expected, "dp-run's children are not the graph's nodes, one each"
    return nodes


def _cmdline(pid):
    with open(f"/proc/{pid}/cmdline", "rb") as f:
        return f.read().replace(b"\0", b" ").decode()


def test_killed_node_fails_the_run_and_leaves_nothing(tmp_path, procs, domain_id):
    scenario = write_scenario(tmp_path / "long.yaml", **LONG)
    run = dp_run(procs, scenario, tmp_path / "out", domain_id)
    nodes = _graph_running(run, tmp_path, scenario)
    allocator = next(p for p in nodes if "dp_control.allocator" in _cmdline(p))
    # Each node runs with the project's DDS profile and one BLAS thread (dp_graph.domain.ros_env).
    environ = dict(v.split(b"=", 1) for v in Path(f"/proc/{allocator}/environ").read_bytes().split(b"\0") if b"=" in v)
    assert environ[b"FASTRTPS_DEFAULT_PROFILES_FILE"].endswith(b"/fastdds.xml")
    assert environ[b"OPENBLAS_NUM_THREADS"] == b"1"
    os.kill(allocator, signal.SIGKILL)
    _, stderr = run.communicate(timeout=60)
    assert run.returncode not in (0, None)
    assert "node 'allocator' exited with code -9" in stderr
    assert "last output lines" in stderr
    assert not [p for p in nodes if alive(p)], "node processes outlived dp-run"


@pytest.mark.parametrize(
    "sig,detection", [(signal.SIGTERM, True), (signal.SIGINT, False)], ids=["SIGTERM-detector", "SIGINT"]
)
def test_signal_stops_every_node(tmp_path, procs, domain_id, sig, detection):
    """With the fault detector (a seventh process) or without: every node goes with dp-run."""
    scenario = write_scenario(tmp_path / "long.yaml", **LONG, fault_detection=detection)
    run = dp_run(procs, scenario, tmp_path / "out", domain_id)
    nodes = _graph_running(run, tmp_path, scenario)
    run.send_signal(sig)
    _, stderr = run.communicate(timeout=60)
    assert run.returncode == 130, stderr
    assert "interrupted" in stderr
    assert not [p for p in nodes if alive(p)], "node processes outlived dp-run"
