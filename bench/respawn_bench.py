"""The ``respawn`` section of ``make bench``: how long a SIGKILLed node takes to be back under ``dp-run --respawn``.

One real-time ``dp-run --realtime --respawn`` of the paper's vehicle holding a
set-point against the current, with ``stern_port`` failed and accommodated at
t = 1 s. Each round SIGKILLs the allocator, the motion controller and the
fault manager in turn; a node's recovery is the time from our ``kill`` to
dp-run's line "node 'X' back", which dp-run prints at the node's first
correct output (``dp_bringup.supervisor.Supervisor._back``: the allocator's first
allocation and the fault manager's first health with the accommodation, the
controller's first demand after it acknowledged the last set-point). The
next kill of the same node waits until its new warm spare is ready. A second,
shorter run with ``--cold-respawn`` measures the same without spares.

Keys: ``respawn_recovery_s`` ({node: median over the kills}),
``respawn_recovery_s_max`` (the largest of those medians), the individual
kills, dp-run's own recovery figures (from the death it saw), the cold
run's medians (``respawn_recovery_s_cold``), and the warm run's real-time
factor, sim time over wall time (``respawn_real_time_factor``: a real-time
graph's pacing, the tests assert only that it is never ahead of the clock).
"""

from __future__ import annotations

import json
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
KILLED = {
    "allocator": "dp_control.allocator",
    "motion_controller": "dp_control.motion_controller",
    "fault_manager": "dp_control.fault_manager",
    "navigation": "dp_control.navigation",
}


def log(msg: str) -> None:
    print(f"[bench {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def scenario(path: Path, duration: float) -> Path:
    data = {
        "name": "respawn-bench",
        "duration": duration,
        "control_rate": 20.0,
        "sim_substeps": 10,
        "anti_windup": True,
        "current": {"speed": 0.3, "direction_deg": 30.0},
        "initial": {"n": 0.0, "e": 0.0, "psi_deg": 0.0},
        "setpoints": [{"t": 0.0, "n": 2.0, "e": -1.5, "psi_deg": 15.0}],
        "faults": [{"t": 1.0, "thruster": "stern_port", "accommodate": True}],
        "vehicle": str(ROOT / "config" / "vehicle.yaml"),
        "controller": str(ROOT / "config" / "controller.yaml"),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def node_pid(parent: int, module: str) -> int | None:
    """The running node ``module`` under dp-run ``parent`` (not a spare still waiting: comm ``spare:...``)."""
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            if int(fields[1]) != parent or fields[0] in ("Z", "X"):
                continue
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                argv = f.read().split(b"\0")
            with open(f"/proc/{entry}/comm") as f:
                comm = f.read().strip()
        except (OSError, IndexError, ValueError):
            continue
        if module.encode() in argv and not comm.startswith("spare:"):
            return int(entry)
    return None


def spare_ready(log_path: Path) -> bool:
    """Every warm spare started into this node log has finished its imports."""
    try:
        text = log_path.read_text(errors="replace")
    except OSError:
        return False
    return text.count("spare ready") >= text.count("warm spare started")


class DpRun:
    def __init__(self, scenario_path: Path, out: Path, domain_id: int, env: dict, *extra: str):
        argv = [
            sys.executable,
            "-m",
            "dp_bringup.run",
            str(scenario_path),
            "--out",
            str(out),
            "--force",
            "--domain-id",
            str(domain_id),
            "--realtime",
            "--respawn",
            "--viz-rate",
            "0",
            "--no-progress",
            *extra,
        ]
        self.out = out
        self.proc = subprocess.Popen(
            argv,
            cwd=ROOT,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        self.lines: list[tuple[float, str]] = []
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.lines.append((time.monotonic(), line.rstrip()))

    def wait_line(self, text: str, after: float, timeout: float) -> float | None:
        """Monotonic time of the first stderr line with ``text`` read after ``after``; None on time-out or exit."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for t, line in list(self.lines):
                if t >= after and text in line:
                    return t
            if self.proc.poll() is not None and not self.reader.is_alive():
                return None
            time.sleep(0.005)
        return None

    def end(self, timeout: float) -> int:
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
                try:
                    os.killpg(self.proc.pid, sig)
                    self.proc.wait(10)
                    break
                except (ProcessLookupError, subprocess.TimeoutExpired):
                    continue
        self.reader.join(5)
        return self.proc.wait()

    def tail(self) -> str:
        return "\n".join(line for _, line in self.lines[-5:])


def kill_rounds(run: DpRun, rounds: int) -> dict[str, list]:
    """SIGKILL each node of KILLED ``rounds`` times; {node: [seconds from kill to dp-run's "back" line or None]}."""
    times: dict[str, list] = {n: [] for n in KILLED}
    for r in range(rounds):
        for node, module in KILLED.items():
            log_path = run.out / "logs" / f"{node}.log"
            deadline = time.monotonic() + 30
            while not spare_ready(log_path) and time.monotonic() < deadline:
                time.sleep(0.05)
            time.sleep(0.5)  # a moment of steady control between two faults
            pid = node_pid(run.proc.pid, module)
            if pid is None:
                times[node].append(None)
                continue
            killed = time.monotonic()
            os.kill(pid, signal.SIGKILL)
            back = run.wait_line(f"node '{node}' back", killed, 20.0)
            times[node].append(None if back is None else round(back - killed, 3))
            log(f"respawn: round {r + 1}, {node}: {times[node][-1]} s")
    return times


def one_run(workdir: Path, domain_id: int, env: dict, rounds: int, duration: float, cold: bool) -> dict:
    name = "cold" if cold else "warm"
    out = workdir / f"respawn-{name}"
    run = DpRun(
        scenario(workdir / f"respawn-{name}.yaml", duration),
        out,
        domain_id,
        env,
        *(("--cold-respawn",) if cold else ()),
    )
    result: dict = {}
    try:
        if run.wait_line("stern_port failed and accommodated", 0.0, 120.0) is None:
            result["error"] = f"the run did not get going: {run.tail()}"
            return result
        result["kills"] = kill_rounds(run, rounds)
    finally:
        rc = run.end(timeout=duration + 120)
    result["rc"] = rc
    summary = out / "summary.json"
    if rc == 0 and summary.is_file():
        s = json.loads(summary.read_text())
        result["dp_run_restarts"] = s.get("restarts")
        result["final_error"] = s.get("final_error")
        result["thrust_limit_violations"] = s.get("thrust_limit_violations")
        result["real_time_factor"] = s.get("real_time_factor")
    else:
        result["error"] = f"dp-run exit {rc}: {run.tail()}"
    return result


def _medians(kills: dict) -> dict:
    return {n: (statistics.median(v) if v and all(x is not None for x in v) else None) for n, v in kills.items()}


def run(res: dict, quick: bool, workdir: Path, domain_id: int) -> None:
    env = dict(os.environ)
    env.pop("DP_EXECUTOR", None)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    rounds = 1 if quick else 3
    log(f"respawn: warm spares, {rounds} round(s) of SIGKILL of {', '.join(KILLED)}")
    warm = one_run(workdir, domain_id, env, rounds, duration=25.0 + 15.0 * rounds, cold=False)
    res["respawn_runs"] = {"warm": warm}
    medians = _medians(warm.get("kills", {}))
    res["respawn_recovery_s"] = medians
    res["respawn_kills_s"] = warm.get("kills")
    done = [v for v in medians.values() if v is not None]
    res["respawn_recovery_s_max"] = max(done) if len(done) == len(KILLED) else None
    seen: dict[str, list] = {}
    for r in warm.get("dp_run_restarts") or []:
        seen.setdefault(r["node"], []).append(r["recovery_s"])
    res["respawn_dp_run_recovery_s"] = seen or None  # from the death dp-run saw, per kill
    # Sim time over wall time of this real-time run: its pacing, which test_realtime.py does not bound.
    res["respawn_real_time_factor"] = warm.get("real_time_factor")
    log(f"respawn: cold restarts (--cold-respawn), {rounds} round(s)")
    cold = one_run(workdir, domain_id, env, rounds, duration=25.0 + 15.0 * rounds, cold=True)
    res["respawn_runs"]["cold"] = cold
    res["respawn_recovery_s_cold"] = _medians(cold.get("kills", {}))
    log(f"respawn: warm {medians}, cold {res['respawn_recovery_s_cold']}")
