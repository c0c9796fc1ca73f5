"""dp-run never waits without a bound, and Ctrl-C ends it: a recorder that stops keeping up (SIGSTOPped by us).

* A run whose recorder is stopped mid-run ends on ``--record-timeout`` with exit 7, a
  summary naming the short topics with their counts, and a closed bag dp-replay reads.
* SIGINT while dp-run waits on that recorder (no limit in sight) ends it at once, every
  node process reaped.
* Across two network namespaces (as root), a link throttled by tbf while the control
  side waits for the other side's states: SIGINT ends it within seconds.
"""

from __future__ import annotations

import json
import os
import signal
import time

import pytest
from nav_msgs.msg import Odometry

from dp_analysis.analysis import message_counts

from .helpers import BIN, Probe, alive, children_of, dp_run, run_cli, wait_until, write_scenario

EXIT_INCOMPLETE = 7
RECORD_TIMEOUT_S = 5.0
#: dp-run must end within this after SIGINT, however stuck (measured: well under a second; see the output).
SIGINT_BOUND_S = 20.0


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _recorder_of(run) -> int:
    return wait_until(
        lambda: next((p for p in children_of(run.pid) if "dp_bringup.recorder" in _cmdline(p)), None),
        60,
        "the recorder process",
    )


def _stepping(run, probe):
    """Until the simulator has taken some steps (the run is past start-up); the node processes."""
    wait_until(lambda: probe.count("/dp/sim/odom") > 20 or run.poll() is not None, 120, "the run to step")
    assert run.poll() is None, run.communicate()[1]
    return children_of(run.pid)


def _continue(pid: int) -> None:
    try:
        os.kill(pid, signal.SIGCONT)
    except ProcessLookupError:
        pass


def test_stopped_recorder_ends_the_run_on_its_bound(tmp_path, procs, domain_id):
    """Lock-step back-pressure: the run waits for the recorder at most --record-timeout, then exit 7."""
    scenario = write_scenario(tmp_path / "long.yaml", duration=120.0)
    out = tmp_path / "out"
    run = dp_run(procs, scenario, out, domain_id, "--record-timeout", RECORD_TIMEOUT_S)
    recorder = _recorder_of(run)
    probe = Probe(domain_id, {"/dp/sim/odom": Odometry})
    try:
        nodes = _stepping(run, probe)
        os.kill(recorder, signal.SIGSTOP)
        stopped = time.monotonic()
        _, stderr = run.communicate(timeout=RECORD_TIMEOUT_S + 90)
    finally:
        probe.close()
        _continue(recorder)
    ended_s = time.monotonic() - stopped
    assert run.returncode == EXIT_INCOMPLETE, stderr
    assert "the recorder to catch up" in stderr and "incomplete" in stderr
    assert not [p for p in nodes if alive(p)], "node processes outlived dp-run"

    summary = json.loads((out / "summary.json").read_text())
    incomplete = summary["incomplete"]
    assert incomplete["exit_code"] == EXIT_INCOMPLETE and "catch up" in incomplete["reason"]
    N = 120 * 20
    odom = incomplete["topics"]["/dp/sim/odom"]
    assert odom["expected"] == N + 1 and odom["recorded"] < N + 1
    assert all(c["recorded"] < c["expected"] for c in incomplete["topics"].values())
    assert incomplete["waited_s"] >= RECORD_TIMEOUT_S
    # The bag is closed (its recorder got SIGCONT with its SIGINT) and agrees with the summary.
    assert (out / "bag" / "metadata.yaml").is_file()
    assert summary["messages"]["/dp/sim/odom"] == odom["recorded"]
    # Readable: its index gives every topic's count, as the summary has them. (dp-replay's metrics
    # may still refuse it: a recorder stopped early may hold no message of a topic they need.)
    counts = message_counts(out / "bag")
    assert counts["/dp/sim/odom"] == odom["recorded"]
    assert all(counts.get(t, 0) == c["recorded"] for t, c in incomplete["topics"].items()), (counts, incomplete)
    replay = run_cli([BIN / "dp-replay", out / "bag", "--json"], domain_id, timeout=120)
    if replay.returncode == 0:
        assert json.loads(replay.stdout)["messages"]["/dp/sim/odom"] == odom["recorded"]
    else:
        assert replay.returncode == 2 and "missing topics" in replay.stderr, replay.stderr
    print(
        f"stopped recorder: exit {run.returncode} {ended_s:.1f} s after SIGSTOP; the wait lasted "
        f"{incomplete['waited_s']:.2f} s for a bound of {RECORD_TIMEOUT_S:g} s "
        f"(overrun {incomplete['waited_s'] - RECORD_TIMEOUT_S:.3f} s); odom {odom['recorded']} of {odom['expected']}"
    )


def test_sigint_ends_a_run_stuck_on_its_recorder(tmp_path, procs, domain_id):
    """Real time: the final step taken, dp-run waits for a stopped recorder; SIGINT ends it, nodes reaped."""
    duration = 8.0
    scenario = write_scenario(tmp_path / "rt.yaml", duration=duration)
    out = tmp_path / "out"
    run = dp_run(procs, scenario, out, domain_id, "--realtime", "--record-timeout", 3600)
    recorder = _recorder_of(run)
    # Transient-local as the recorder's own subscription: every state, late joiner or not.
    probe = Probe(domain_id, {"/dp/sim/odom": Odometry})
    try:
        nodes = _stepping(run, probe)
        os.kill(recorder, signal.SIGSTOP)
        # The simulator's final step: from here dp-run only waits for the recorder.
        N = round(duration * 20)
        wait_until(
            lambda: probe.count("/dp/sim/odom") >= N + 1 or run.poll() is not None, duration + 60, "the final step"
        )
        assert run.poll() is None, run.communicate()[1]
        sent = time.monotonic()
        run.send_signal(signal.SIGINT)
        _, stderr = run.communicate(timeout=SIGINT_BOUND_S)
        ended_s = time.monotonic() - sent
    finally:
        probe.close()
        _continue(recorder)
    assert run.returncode == 130, stderr
    assert "interrupted" in stderr
    assert not [p for p in nodes if alive(p)], "node processes outlived dp-run"
    print(f"SIGINT while waiting on a stopped recorder: dp-run ended {ended_s:.2f} s later; its stderr:\n{stderr}")


@pytest.mark.netns
def test_sigint_ends_a_split_run_on_a_throttled_link(tmp_path, netns_pair, domain_id):
    """vehicle_sim alone on one side, a tbf limit far below its states' rate: SIGINT still ends the other side."""
    pair = netns_pair
    drive, control = pair.a, pair.b
    duration = 20.0
    scenario = write_scenario(tmp_path / "tbf.yaml", duration=duration)
    common = ["--realtime", "--domain-id", domain_id, "--no-progress", "--timeout", 120, "--record-timeout", 3600]
    nodes = "navigation,motion_controller,allocator,fault_manager,recorder"
    drive_argv = [BIN / "dp-run", scenario, *common, "--out", tmp_path / "d", "--nodes", "vehicle_sim", "--no-timeline"]
    drives = pair.start(drive, drive_argv, domain_id)
    controls = pair.start(
        control, [BIN / "dp-run", scenario, *common, "--out", tmp_path / "c", "--nodes", nodes], domain_id
    )
    mcap = tmp_path / "c" / "bag" / "bag.mcap"
    wait_until(
        lambda: mcap.exists() and mcap.stat().st_size > 0 or controls.poll() is not None, 180, "the split run to step"
    )
    assert controls.poll() is None, controls.communicate()[1]
    pair.rate_limit("24kbit")
    # The drive side ends on its own after the final step; the control side then waits for states
    # that cannot all cross the link (or for the simulator's reply to cross it).
    drives.communicate(timeout=duration + 60)
    assert controls.poll() is None, controls.communicate()[1]
    sent = time.monotonic()
    controls.send_signal(signal.SIGINT)
    _, stderr = controls.communicate(timeout=SIGINT_BOUND_S)
    ended_s = time.monotonic() - sent
    assert controls.returncode == 130, stderr
    assert not pair.pids_in(control), "node processes outlived dp-run on the control side"
    print(f"tbf 24 kbit/s: the control side's dp-run ended {ended_s:.2f} s after SIGINT")
