"""A lock-step soak: ten simulated minutes, every step once on every topic, no node growing.

Apart from the real-time reliability tests: it is bound by CPU, not by the wall clock, so it
runs beside the other CPU-bound files rather than in the wall-clock group (test/conftest.py).
"""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

from dp_bringup.graph_spec import NODES
from dp_graph import names

from .helpers import children_of, dp_run, write_scenario


def stamp_s(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _rss_kb(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def _node_name(pid: int) -> str | None:
    """The graph node a child of dp-run runs (its module's last part), or None for any other process.

    Only the nodes' processes are sampled: dp-run's fork server also is its child while the
    nodes start.
    """
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return None
    module = argv[argv.index(b"-m") + 1].decode() if b"-m" in argv[:-1] else ""
    return module.rsplit(".", 1)[-1] if module in GRAPH_MODULES else None


#: The modules of the soak's processes (no fault detector, no visualizer in lock-step).
GRAPH_MODULES = set(NODES.values())

#: Simulated seconds: 10 minutes (12 000 steps at 20 Hz); DP_SOAK_S shortens or
#: lengthens it (the 2-hour soak belongs in make bench).
SOAK_S = float(os.environ.get("DP_SOAK_S", "600"))


def test_soak_lockstep_ten_minutes(tmp_path, procs, domain_id):
    """10 simulated minutes in lock-step: every step exactly once on every topic, no node growing > 10 MB RSS."""
    from dp_analysis.analysis import iter_messages

    scenario = write_scenario(
        tmp_path / "soak.yaml",
        duration=SOAK_S,
        setpoints=[
            {"t": 0.0, "n": 0.0, "e": 0.0, "psi_deg": 0.0},
            {"t": 20.0, "n": 10.0, "e": 10.0, "psi_deg": 90.0},
            {"t": 300.0, "n": -5.0, "e": 3.0, "psi_deg": -45.0},
        ],
    )
    out = tmp_path / "out"
    run = dp_run(procs, scenario, out, domain_id)
    samples: dict[str, list[tuple[float, int]]] = {}
    stop = threading.Event()

    def sample():
        # Sampled from the first step on (the bag's first write), every 0.2 s, until dp-run ends.
        while not stop.is_set() and run.poll() is None:
            pids = children_of(run.pid)
            procs.known_children.update(pids)
            if (out / "bag").is_dir() and any((out / "bag").glob("*.mcap")):
                now = time.monotonic()
                for pid in pids:
                    rss, name = _rss_kb(pid), _node_name(pid)
                    if rss is not None and name is not None:
                        samples.setdefault(name, []).append((now, rss))
            stop.wait(0.2)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    try:
        _, stderr = run.communicate(timeout=600)
    finally:
        stop.set()
        sampler.join(timeout=5)
    assert run.returncode == 0, stderr
    N = round(SOAK_S * 20.0)
    result = json.loads((out / "summary.json").read_text())
    counts = result["messages"]
    for topic in names.PER_STEP_TOPICS:
        assert counts[names.resolve(topic, "")] == N, (topic, counts)
    for topic in names.PER_STATE_TOPICS:
        assert counts[names.resolve(topic, "")] == N + 1, (topic, counts)
    # Each step exactly once, in order: the stamps are t_k for k = 0 .. N.
    stamps = {"/dp/sim/odom": [], "/dp/thruster_cmd": []}
    for topic, _, msg in iter_messages(out / "bag", set(stamps)):
        stamps[topic].append(round(stamp_s(msg) * 20.0))
    assert stamps["/dp/sim/odom"] == list(range(N + 1))
    assert stamps["/dp/thruster_cmd"] == list(range(N))

    growth = {}
    for name, series in samples.items():
        assert len(series) >= 20, f"too few RSS samples of {name}: {len(series)}"
        q = len(series) // 4
        first = sum(r for _, r in series[:q]) / q
        last = sum(r for _, r in series[-q:]) / q
        growth[name] = (last - first) / 1024.0
    assert {"vehicle_sim", "allocator", "motion_controller", "recorder"} <= set(growth), growth
    print(
        "RSS growth first -> last quarter (MB): "
        + ", ".join(f"{n} {g:+.2f}" for n, g in sorted(growth.items()))
        + f"; wall {result['wall_time']:.1f} s for {N} steps"
    )
    assert max(growth.values()) < 10.0, growth
