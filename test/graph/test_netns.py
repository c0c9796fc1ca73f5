"""The graph split over two network namespaces joined by one veth pair, and the link failing (issue 11).

Run as root (CI is); elsewhere these tests skip with the reason. ``-m netns``
runs them alone. Each test is one real-time run across the two "hosts",
with several properties read from it (test budget: about 40 s each).

* Drive cabinet: ``vehicle_sim`` alone on one side, the controllers on the
  other; a 2 s partition must fail safe (0 N at the drives while cut off,
  back at the set-point after, no node dead, no fault detected).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import pytest

from .helpers import BIN, REPO, wait_until, write_scenario

pytestmark = pytest.mark.netns

SETPOINT = {"t": 0.0, "n": 1.0, "e": -0.5, "psi_deg": 5.0}
CONTROL_NODES = "navigation,motion_controller,allocator,fault_manager,recorder"
#: The drives' command timeout (vehicle_sim's default) and the control step.
COMMAND_TIMEOUT = 0.5
DT = 1.0 / 20.0
PARTITION_S = 2.0
#: "Back at the set-point": within this of it (the 2 s at 0 N drift the vehicle about 0.4 m in the 0.3 m/s current).
BACK_M = 0.1


def dp_run(pair, side, scenario: Path, out: Path, domain_id: int, *extra):
    return pair.start(side, [BIN / "dp-run", scenario, "--realtime", "--out", out, "--domain-id", domain_id,
                             "--no-progress", *extra], domain_id)


def read_log(path: Path) -> list[dict]:
    if not path.exists():
        return []
    lines = path.read_text().splitlines()
    return [json.loads(line) for line in lines[:-1]] + ([json.loads(lines[-1])] if lines and lines[-1].endswith("}") else [])


def held_at_setpoint(path: Path, seconds: float) -> bool:
    """The drives have applied thrust for ``seconds`` (the loop is holding against the current)."""
    forces = [m for m in read_log(path) if m["topic"] == "force"]
    return len(forces) > seconds / DT and any(abs(f) > 1.0 for f in forces[-1]["force"])


def error_m(m: dict) -> float:
    return math.hypot(m["n"] - SETPOINT["n"], m["e"] - SETPOINT["e"])


def test_drive_cabinet_partition_fails_safe(tmp_path, netns_pair, domain_id):
    """2 s without the controllers: 0 N within the timeout, back at the set-point after, nobody dead, nothing detected."""
    from dp_sim.analysis import read_messages

    pair = netns_pair
    drive, control = pair.a, pair.b
    scenario = write_scenario(tmp_path / "cabinet.yaml", duration=16.0, setpoints=[SETPOINT],
                              initial={"n": SETPOINT["n"], "e": SETPOINT["e"], "psi_deg": SETPOINT["psi_deg"]})
    log = tmp_path / "drives.jsonl"
    pair.start(drive, [BIN / "python", REPO / "test" / "graph" / "topic_log.py", log], domain_id)
    drives = dp_run(pair, drive, scenario, tmp_path / "drive", domain_id, "--nodes", "vehicle_sim", "--no-timeline")
    controls = dp_run(pair, control, scenario, tmp_path / "control", domain_id, "--nodes", CONTROL_NODES)

    wait_until(lambda: held_at_setpoint(log, 5.0) or drives.poll() is not None or controls.poll() is not None,
               90, "the split graph to hold station for 5 s")
    assert drives.poll() is None and controls.poll() is None, (drives.communicate()[1], controls.communicate()[1])
    down, up = pair.partition(PARTITION_S)

    _, control_err = controls.communicate(timeout=90)
    _, drive_err = drives.communicate(timeout=30)
    # No node died on either side (a death ends a dp-run with exit 3), each side saw the final step.
    assert controls.returncode == 0, control_err
    assert drives.returncode == 0, drive_err
    host = json.loads((tmp_path / "drive" / "host.json").read_text())
    assert host["ended"] == "final step" and host["nodes"] == ["vehicle_sim"]

    messages = read_log(log)
    forces = [m for m in messages if m["topic"] == "force"]
    cut = [m for m in forces if down < m["t"] < up]
    first_zero = next((m for m in cut if all(f == 0.0 for f in m["force"])), None)
    assert first_zero is not None, "the drives never went to 0 N while cut off from the controllers"
    zero_s = first_zero["t"] - down
    # Nothing stale applied after the timeout tripped, until the link came back.
    assert all(all(f == 0.0 for f in m["force"]) for m in cut if m["t"] >= first_zero["t"])
    assert any(any(f != 0.0 for f in m["force"]) for m in forces if m["t"] > up + 0.5), "no thrust after the link returned"

    thrust_back_s = next(m["t"] for m in forces if m["t"] > up and any(f != 0.0 for f in m["force"])) - up

    states = [m for m in messages if m["topic"] == "odom"]
    before = max(error_m(m) for m in states if down - 2.0 < m["t"] < down)
    assert before < BACK_M, f"not holding station before the partition ({before:.3f} m off)"
    worst = max(error_m(m) for m in states if m["t"] > down)
    worst_t = next(m["t"] for m in states if m["t"] > down and error_m(m) == worst)
    back = next((m for m in states if m["t"] > worst_t and error_m(m) <= BACK_M), None)
    assert back is not None, f"not back within {BACK_M} m of the set-point after the partition (worst {worst:.3f} m)"
    assert all(error_m(m) <= BACK_M for m in states if m["t"] >= back["t"]), "left the set-point again"
    recovery_s = back["t"] - up

    result = json.loads((tmp_path / "control" / "summary.json").read_text())
    assert result["thrust_limit_violations"] == 0
    # No fault taken for one: the fault manager announced every thruster healthy all along, and
    # the allocator never ran with one removed. (The fault detector is not in this run: in a
    # real-time split run it published no status at all, a gap of its own, see README.)
    recorded, _ = read_messages(tmp_path / "control" / "bag", {"/dp/thruster_health", "/dp/allocation"})
    assert recorded["/dp/thruster_health"] and all(all(e == 1.0 for e in h.effectiveness) for h in recorded["/dp/thruster_health"])
    assert all(all(m.healthy) for m in recorded["/dp/allocation"])
    print(f"drive cabinet: 0 N {zero_s:.3f} s after the link went down (timeout {COMMAND_TIMEOUT} s, step {DT} s); "
          f"thrust again {thrust_back_s:.2f} s after it returned; worst drift {worst:.3f} m; "
          f"back within {BACK_M} m {recovery_s:.2f} s after it returned")
