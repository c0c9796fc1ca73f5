"""CLIs that always work: 20 set-points in a row against a real-time graph, and plain words when no graph is there."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from pathlib import Path

from nav_msgs.msg import Odometry

from dp_graph import contract
from dp_interfaces.msg import ControllerStatus

from .helpers import BIN, Probe, dp_run, wait_until, write_scenario


def setpoints(count: int):
    """A walk over a 5 x 4 grid of 0.5 m, turning 5 deg per call (n, e in m, psi in deg).

    Each set-point differs from the one before; the last is near enough to the one before it
    for the vehicle, which follows the walk, to settle on it within seconds of the last call.
    """
    return [(0.5 * (i % 5 - 2), 0.5 * (i // 5) - 0.75, float(5 * i - 45)) for i in range(count)]


#: dp-setpoint's entry point (``dp_control.cli:setpoint_main``, what the console script runs) in a process started
#: ahead of its call: it imports rclpy and the project while the call before it runs, then reads its arguments from
#: stdin when its turn comes. The call itself, from its ROS context and node to the controller's answer, is
#: dp-setpoint's, a new process for each call, and each starts only once the one before it has ended.
WARM_SETPOINT = (
    "import sys\nfrom dp_control.cli import setpoint_main\nsys.exit(setpoint_main(sys.stdin.readline().split()))"
)


def warm_setpoint(procs, domain_id: int) -> subprocess.Popen:
    popen = subprocess.Popen(
        [sys.executable, "-c", WARM_SETPOINT],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "ROS_DOMAIN_ID": str(domain_id)},
    )
    procs.popens.append(popen)  # reaped with the rest
    return popen


def test_twenty_setpoints_in_a_row_are_all_acknowledged(tmp_path, procs, domain_id):
    scenario = write_scenario(
        tmp_path / "rt.yaml", duration=150.0, setpoints=[{"t": 0.0, "n": 0.0, "e": 0.0, "psi_deg": 0.0}]
    )
    run = dp_run(procs, scenario, tmp_path / "out", domain_id, "--realtime")  # the recorder runs, and matches first
    following = warm_setpoint(procs, domain_id)
    probe = Probe(
        domain_id,
        {"/dp/sim/odom": (Odometry, contract.QOS_VIEW), "/dp/controller/status": (ControllerStatus, contract.QOS_VIEW)},
    )
    try:
        wait_until(lambda: probe.count("/dp/controller/status") > 10 or run.poll() is not None, 90, "the graph to run")
        assert run.poll() is None, run.communicate()[1]
        targets = setpoints(20)
        for i, (n, e, psi) in enumerate(targets):
            call = following
            call.stdin.write(f"{n} {e} {psi}\n")
            call.stdin.flush()
            following = warm_setpoint(procs, domain_id) if i + 1 < len(targets) else None
            stdout, stderr = call.communicate(timeout=60)
            assert call.returncode == 0, f"call {i + 1} of 20: {stderr}"
            assert "acknowledged by the controller" in stdout
        n, e, psi = targets[-1]
        mark = probe.count("/dp/controller/status")
        wait_until(lambda: probe.count("/dp/controller/status") > mark + 5, 10, "controller steps after the last call")
        last = probe.since("/dp/controller/status")[-1]
        assert (last.eta_ref[0], last.eta_ref[1]) == (n, e)
        assert math.isclose(last.eta_ref[2], math.radians(psi), abs_tol=1e-9)

        def at_last_setpoint() -> bool:
            odom = probe.since("/dp/sim/odom")[-1:]
            if not odom:
                return False
            eta, _ = contract.state_of(odom[0])
            heading = math.degrees(math.remainder(eta[2] - math.radians(psi), 2 * math.pi))
            return math.hypot(eta[0] - n, eta[1] - e) < 0.05 and abs(heading) < 0.5

        wait_until(at_last_setpoint, 60, "the vehicle to reach the last set-point")
        assert run.poll() is None
    finally:
        probe.close()


def test_no_graph_is_said_plainly(procs, domain_id):
    # Four independent commands on an empty domain, side by side (each mostly waits out its timeout).
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
    started = {
        "status": procs.start([BIN / "dp-status", "--once", "--timeout", "1.5"], env=env),
        "setpoint": procs.start(
            [BIN / "dp-setpoint", "1", "2", "3", "--timeout", "1.5", "--namespace", "nobody"], env=env
        ),
        "fault": procs.start([BIN / "dp-fault", "stern_port", "--timeout", "1.5"], env=env),
        "bad": procs.start([BIN / "dp-setpoint", "1", "2", "3", "--namespace", "9lives"], env=env),
    }
    done = {}
    for name, popen in started.items():
        _, stderr = popen.communicate(timeout=60)
        done[name] = (popen.returncode, stderr)
    status, setpoint, fault, bad = (done[k] for k in ("status", "setpoint", "fault", "bad"))
    assert status[0] == 3
    assert "no DP graph found" in status[1] and f"ROS_DOMAIN_ID={domain_id}" in status[1]
    assert setpoint[0] == 3
    assert "no motion_controller subscribed to /nobody/dp/setpoint" in setpoint[1]
    assert fault[0] == 3 and "no fault manager serving /dp/fault_manager/set_thruster_fault" in fault[1]
    assert bad[0] == 2 and "not a valid ROS namespace" in bad[1]


def _sigint_ignored() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def test_dp_status_stops_on_sigint_even_when_started_with_it_ignored(procs, domain_id):
    """A shell's background job starts with SIGINT ignored: ``kill -INT`` must still stop the view at once."""
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
    err = subprocess.PIPE
    status = subprocess.Popen(
        [BIN / "dp-status", "--timeout", "60"], env=env, stderr=err, text=True, preexec_fn=_sigint_ignored
    )
    procs.popens.append(status)
    # It is looking for a graph on an empty domain: past its imports and the ROS start, the loop runs.
    wait_until(lambda: _has_participant(status.pid) or status.poll() is not None, 60, "dp-status to start")
    status.send_signal(signal.SIGINT)
    _, stderr = status.communicate(timeout=30)  # without the handler it would wait out its 60 s
    assert status.returncode == 0, stderr
    assert "dp-status: stopped" in stderr


def _has_participant(pid: int) -> bool:
    """The process has opened its DDS sockets (a UDP socket), i.e. rclpy is initialised."""
    try:
        fds = list(Path(f"/proc/{pid}/fd").iterdir())
    except OSError:
        return False
    return sum(1 for fd in fds if _is_socket(fd)) >= 2


def _is_socket(fd: Path) -> bool:
    try:
        return os.readlink(fd).startswith("socket:")
    except OSError:
        return False


def test_params_file_applies_under_a_namespace(tmp_path, procs, domain_id):
    """config/nodes.yaml's keys (/** and /**/<node>) reach a node started in a namespace, from any directory."""
    from diagnostic_msgs.msg import DiagnosticArray

    from .helpers import REPO

    params = tmp_path / "nodes.yaml"
    params.write_text(
        (REPO / "config" / "nodes.yaml").read_text().replace("watchdog_timeout: 0.5", "watchdog_timeout: 0.7")
    )
    node = procs.start(
        [BIN / "dp-allocator", "--ros-args", "--params-file", params, "-r", "__ns:=/v1"],
        cwd=tmp_path,
        env={**os.environ, "ROS_DOMAIN_ID": str(domain_id)},
    )
    probe = Probe(domain_id, {"/v1/diagnostics": (DiagnosticArray, contract.QOS_MONITOR)})
    try:

        def watchdog_timeout():
            for array in probe.since("/v1/diagnostics"):
                for status in array.status:
                    if status.name == "v1/allocator: watchdog":
                        return {kv.key: kv.value for kv in status.values}["timeout_s"]
            return None

        assert (
            wait_until(lambda: watchdog_timeout() or node.poll() is not None, 30, "the allocator's diagnostics")
            == "0.7"
        )
    finally:
        probe.close()
