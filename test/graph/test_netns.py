"""The graph split over two network namespaces joined by one veth pair, and the link failing.

Run as root (CI is); elsewhere these tests skip with the reason. ``-m netns``
runs them alone. Each test is one real-time run across the two "hosts",
with several properties read from it (test budget: about 40 s each).

* Drive cabinet: ``vehicle_sim`` alone on one side, the controllers on the
  other; a 2 s partition must fail safe (0 N at the drives while cut off,
  back at the set-point after, no node dead, no fault detected).
* Vessel/shore: the vessel (vehicle_sim, navigation, motion_controller,
  allocator) cut off from the shore (fault_manager, recorder, timeline, CLIs)
  for 10 s keeps station with its last configuration; afterwards the shore
  has everything (the bag is complete) and a fresh CLI there sees the
  accommodated state, nothing stale. (Whether IAE and step rate stay within
  the run-to-run spread is measured by ``make bench``, section netns.)
"""

from __future__ import annotations

import json
import math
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
    return pair.start(
        side,
        [
            BIN / "dp-run",
            scenario,
            "--realtime",
            "--out",
            out,
            "--domain-id",
            domain_id,
            "--no-progress",
            "--timeout",
            "120",
            *extra,
        ],
        domain_id,
    )


def read_log(path: Path) -> list[dict]:
    if not path.exists():
        return []
    lines = path.read_text().splitlines()
    return [json.loads(line) for line in lines[:-1]] + (
        [json.loads(lines[-1])] if lines and lines[-1].endswith("}") else []
    )


def held_at_setpoint(path: Path, seconds: float) -> bool:
    """The drives have applied thrust for ``seconds`` (the loop is holding against the current)."""
    forces = [m for m in read_log(path) if m["topic"] == "force"]
    return len(forces) > seconds / DT and any(abs(f) > 1.0 for f in forces[-1]["force"])


def error_m(m: dict) -> float:
    return math.hypot(m["n"] - SETPOINT["n"], m["e"] - SETPOINT["e"])


def test_drive_cabinet_partition_fails_safe(tmp_path, netns_pair, domain_id):
    """2 s without the controllers: 0 N on the timeout, back at the set-point after, nobody dead, nothing detected."""
    from dp_analysis.analysis import read_messages

    pair = netns_pair
    drive, control = pair.a, pair.b
    scenario = write_scenario(
        tmp_path / "cabinet.yaml",
        duration=16.0,
        setpoints=[SETPOINT],
        initial={"n": SETPOINT["n"], "e": SETPOINT["e"], "psi_deg": SETPOINT["psi_deg"]},
    )
    log = tmp_path / "drives.jsonl"
    pair.start(drive, [BIN / "python", REPO / "test" / "graph" / "topic_log.py", log], domain_id)
    drives = dp_run(pair, drive, scenario, tmp_path / "drive", domain_id, "--nodes", "vehicle_sim", "--no-timeline")
    controls = dp_run(pair, control, scenario, tmp_path / "control", domain_id, "--nodes", CONTROL_NODES)

    wait_until(
        lambda: held_at_setpoint(log, 5.0) or drives.poll() is not None or controls.poll() is not None,
        90,
        "the split graph to hold station for 5 s",
    )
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
    # Cut off: from the link's going down to its ends' being set up again (traffic may pass
    # a little before ``up``, which waits for the carrier to show).
    cut = [m for m in forces if down < m["t"] < pair.restoring]
    first_zero = next((m for m in cut if all(f == 0.0 for f in m["force"])), None)
    assert first_zero is not None, "the drives never went to 0 N while cut off from the controllers"
    zero_s = first_zero["t"] - down
    # Nothing stale applied after the timeout tripped, until the link came back.
    assert all(all(f == 0.0 for f in m["force"]) for m in cut if m["t"] >= first_zero["t"])
    assert any(any(f != 0.0 for f in m["force"]) for m in forces if m["t"] > up + 0.5), (
        "no thrust after the link returned"
    )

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
    assert recorded["/dp/thruster_health"] and all(
        all(e == 1.0 for e in h.effectiveness) for h in recorded["/dp/thruster_health"]
    )
    assert all(all(m.healthy) for m in recorded["/dp/allocation"])
    print(
        f"drive cabinet: 0 N {zero_s:.3f} s after the link went down (timeout {COMMAND_TIMEOUT} s, step {DT} s); "
        f"thrust again {thrust_back_s:.2f} s after it returned; worst drift {worst:.3f} m; "
        f"back within {BACK_M} m {recovery_s:.2f} s after it returned"
    )


VESSEL_NODES = "vehicle_sim,navigation,motion_controller,allocator"
SHORE_NODES = "fault_manager,recorder"
ACCOMMODATED = [1.0, 1.0, 0.0, 1.0]  # stern_port removed


def test_vessel_keeps_station_through_a_shore_partition(tmp_path, netns_pair, domain_id):
    """10 s without the shore: no step lost, thrust and the accommodation kept; the shore catches up after."""
    from dp_analysis.analysis import read_messages

    pair = netns_pair
    vessel, shore = pair.a, pair.b
    duration = 24.0
    scenario = write_scenario(
        tmp_path / "shore.yaml",
        duration=duration,
        setpoints=[SETPOINT],
        initial={"n": SETPOINT["n"], "e": SETPOINT["e"], "psi_deg": SETPOINT["psi_deg"]},
        faults=[{"t": 1.0, "thruster": "stern_port", "accommodate": True}],
    )
    log = tmp_path / "vessel.jsonl"
    pair.start(vessel, [BIN / "python", REPO / "test" / "graph" / "topic_log.py", log], domain_id)
    on_vessel = dp_run(pair, vessel, scenario, tmp_path / "vessel", domain_id, "--nodes", VESSEL_NODES, "--no-timeline")
    on_shore = dp_run(pair, shore, scenario, tmp_path / "shore", domain_id, "--nodes", SHORE_NODES)

    def accommodated_and_holding():
        messages = read_log(log)
        return any(
            m["topic"] == "allocation" and m["effectiveness"] == ACCOMMODATED for m in messages
        ) and held_at_setpoint(log, 5.0)

    wait_until(
        lambda: accommodated_and_holding() or on_vessel.poll() is not None or on_shore.poll() is not None,
        90,
        "the vessel holding station with stern_port accommodated",
    )
    assert on_vessel.poll() is None and on_shore.poll() is None, (on_vessel.communicate()[1], on_shore.communicate()[1])
    down, up = pair.partition(10.0)
    # A fresh CLI on the shore after the link returned: it learns the vessel's state anew.
    wait_until(
        lambda: any(m["topic"] == "odom" and m["t"] > up + 1.0 for m in read_log(log)),
        20,
        "steps after the link returned",
    )
    status = pair.run(shore, [BIN / "dp-status", "--once", "--json", "--timeout", "20"], domain_id, timeout=60)

    _, shore_err = on_shore.communicate(timeout=90)
    # The vessel's dp-run ends by itself (its final step, the linger, then stopping its four nodes):
    # once, on a loaded two-core host, that took more than 30 s after the shore's had ended.
    _, vessel_err = on_vessel.communicate(timeout=90)
    assert on_shore.returncode == 0, shore_err
    assert on_vessel.returncode == 0, vessel_err

    messages = read_log(log)
    states = [m for m in messages if m["topic"] == "odom"]
    during = [m for m in states if down <= m["t"] <= up]
    # The vessel stepped on while the shore was away, each state once and in order ...
    gaps = [b["t"] - a["t"] for a, b in zip(during, during[1:])]
    assert during and all(g > 0.0 for g in gaps), "a state repeated or out of order during the partition"
    # ... held station with thrust (the drives never timed out: their allocator is on board) ...
    forces = [m for m in messages if m["topic"] == "force" and down <= m["t"] <= up]
    assert all(any(f != 0.0 for f in m["force"]) for m in forces), "the drives went to 0 N without the shore"
    assert max(error_m(m) for m in during) < BACK_M, "the vessel drifted off while the shore was away"
    # ... and with the configuration it had: the allocator kept stern_port removed.
    allocations = [m for m in messages if m["topic"] == "allocation" and m["t"] >= down]
    assert allocations and all(m["effectiveness"] == ACCOMMODATED for m in allocations)

    # The recorder on the shore holds every state and applied force, the partition's included.
    result = json.loads((tmp_path / "shore" / "summary.json").read_text())
    N = round(duration / DT)
    assert result["messages"]["/dp/sim/odom"] >= N + 1 and result["messages"]["/dp/sim/thruster_force"] >= N
    recorded, _ = read_messages(tmp_path / "shore" / "bag", {"/dp/thruster_health", "/dp/sim/odom", "/dp/allocation"})
    assert list(recorded["/dp/thruster_health"][-1].effectiveness) == ACCOMMODATED
    # No step lost: every state the vessel took during the partition reached the shore's bag, and the
    # allocator's steps there run on without a hole. (How fast the vessel stepped meanwhile is
    # the bench's figure, partition_shore_steps_per_s.)
    shore_states = {round(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, 6) for m in recorded["/dp/sim/odom"]}
    missing = [m["t"] for m in during if round(m["t"], 6) not in shore_states]
    assert not missing, f"{len(missing)} of the {len(during)} partition-time states are not in the shore's bag"
    steps = [m.step for m in recorded["/dp/allocation"]]
    assert steps == list(range(steps[0], steps[0] + len(steps))), "an allocation step lost or repeated"
    # The shore caught up: a fresh dp-status there sees stern_port out of the allocation and
    # physically failed (transient-local health from the vessel), nothing stale.
    assert status.returncode == 0, status.stderr
    snapshot = json.loads(status.stdout)
    stern = next(t for t in snapshot["thrusters"] if t["name"] == "stern_port")
    assert not stern["in_allocation"] and not stern["physically_working"] and stern["effectiveness"] == 0.0
    assert all(t["in_allocation"] for t in snapshot["thrusters"] if t["name"] != "stern_port")
    print(
        f"vessel/shore: {len(during)} steps during the 10 s partition (largest gap {max(gaps):.3f} s), "
        f"largest error {max(error_m(m) for m in during):.3f} m; "
        f"shore bag {result['messages']['/dp/sim/odom']} states, allocation steps {steps[0]}..{steps[-1]}"
    )
