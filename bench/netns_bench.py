"""Bench section ``netns``: the graph split over two network namespaces and the link cut.

Needs root (network namespaces); otherwise the section records why it was
skipped. Uses the test harness (test/graph/netns.py) and the drives-side
logger (test/graph/topic_log.py), which sees the applied force and the state
where the simulator runs, whatever the link does.

* ``partition_drive_*``: drive-cabinet topology (vehicle_sim alone on one side),
  2 s partition while holding station: time from link-down to 0 N at every
  drive; from link-up to thrust again; from link-up to within 0.1 m of the set-point.
* ``partition_shore_*``: vessel/shore topology (vehicle_sim, navigation,
  motion_controller, allocator on the vessel; fault_manager, recorder and the
  timeline on the shore), starting at the set-point in a 0.3 m/s current.
  Position IAE (|n error| + |e error|, m s, from ``IAE_FROM_S`` after the first
  step, where the partition starts, to the end: a start-up on a loaded machine is not in it) and step
  rate, from the vessel's own log, of >= 3 runs without a partition and one
  with a 10 s partition from 8 s; ``partition_shore_error_ratio`` = partition
  IAE / median IAE, with the spread (min and max over median) beside it.
* ``congestion_*``: drive-cabinet topology, one run free (its bytes/s through
  the veth size the traffic) and one under a tbf rate of half the busier
  direction's: step rate, IAE, largest error, steps at 0 N at the drives.
"""

from __future__ import annotations

import json
import math
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "test" / "graph"))

from netns import NetnsPair, Unavailable  # noqa: E402

from dp_graph.contract import CONTROL_QOS_ENV  # noqa: E402

BIN = Path(sys.executable).parent
LOGGER = ROOT / "test" / "graph" / "topic_log.py"
SETPOINT = {"t": 0.0, "n": 1.0, "e": -0.5, "psi_deg": 5.0}
VESSEL = "vehicle_sim,navigation,motion_controller,allocator"
SHORE = "fault_manager,recorder"
CONTROL = "navigation,motion_controller,allocator,fault_manager,recorder"
BACK_M = 0.1
#: Congestion: the tbf rate as a share of the busier direction's unconstrained traffic.
CONGESTION_SHARE = 0.5
#: The tbf bucket of the congestion run (more than one full packet, or tbf drops every larger one).
CONGESTION_BURST = "16kb"
#: A shallow-buffered link: two full packets. With tbf's latency of 50 ms the queue holds about
#: ``burst + rate * 50 ms``, so at ~190 kbit/s 16 kB is ~0.7 s of queue and 3 kB ~0.2 s.
SHALLOW_BURST = "3kb"
#: The rate limit starts this many seconds into the run (the graph matched and holding station: a
#: link that degrades under a running vessel; discovery through a congested link is another matter).
CONGESTION_FROM_S = 4.0
#: The rate-limited runs: (key suffix, domain id, extra environment, tbf bucket, what differs).
LIMITED_RUNS = (
    ("", 70, None, CONGESTION_BURST, "best-effort control readers"),
    # The control path's readers reliable (DP_CONTROL_QOS=reliable): what best effort buys.
    ("_reliable", 71, {CONTROL_QOS_ENV: "reliable"}, CONGESTION_BURST, "reliable control readers"),
    # A shallow buffer: what the queue's depth, not the QoS, costs.
    ("_shallow", 72, None, SHALLOW_BURST, "best-effort control readers"),
)
#: dp-run's --timeout in a rate-limited run: the graph is matched before the limit; what may not
#: come in time is the recorder's share of the link (the run's end then fails with exit 4, reported).
LIMITED_TIMEOUT_S = 30.0
#: The congestion runs' length (s).
CONGESTION_S = 24.0
#: Steady traffic is taken from this many seconds after the first step (discovery is over by then).
STEADY_FROM_S = 4.0
#: Station-keeping IAE is taken from this many seconds after the first step on: the partition's start
#: (a start-up on a loaded machine can time the drives out for a second; its tail is not the partition's).
IAE_FROM_S = 8.0


def log(msg: str) -> None:
    print(f"[bench {time.strftime('%H:%M:%S')}] netns: {msg}", file=sys.stderr, flush=True)


def _scenario(path: Path, duration: float, initial: dict) -> Path:
    data = {
        "name": path.stem,
        "duration": duration,
        "control_rate": 20.0,
        "sim_substeps": 10,
        "anti_windup": True,
        "current": {"speed": 0.3, "direction_deg": 30.0},
        "initial": initial,
        "setpoints": [SETPOINT],
        "vehicle": str(ROOT / "config" / "vehicle.yaml"),
        "controller": str(ROOT / "config" / "controller.yaml"),
    }
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _read(path: Path) -> list[dict]:
    out = []
    for line in path.read_text().splitlines() if path.exists() else []:
        if line.endswith("}"):
            out.append(json.loads(line))
    return out


def _error(m: dict) -> float:
    return math.hypot(m["n"] - SETPOINT["n"], m["e"] - SETPOINT["e"])


def _drive_timeouts(log_path: Path, before: float | None) -> int:
    """How many times vehicle_sim's command timeout tripped (its log), before ``before`` (epoch s) if given."""
    count = 0
    for line in log_path.read_text(errors="replace").splitlines() if log_path.exists() else []:
        if "thrusters at 0 N until a fresh command arrives" in line:
            try:
                epoch = float(line.split("[")[2].split("]")[0])
            except (IndexError, ValueError):
                epoch = 0.0
            if before is None or epoch < before:
                count += 1
    return count


#: A shore run whose drives timed out before the partition is run again, at most this often.
MAX_RETRIES = 2


def _clean_run(res: dict, what: str, *args) -> dict:
    """``_split_run(*args)``, again while the drives timed out before the partition (counted in res)."""
    for attempt in range(MAX_RETRIES + 1):
        d = _split_run(*args)
        if d["early_drive_timeouts"] == 0 or attempt == MAX_RETRIES:
            return d
        res["partition_shore_discarded_runs"] = res.get("partition_shore_discarded_runs", 0) + 1
        log(f"{what}: the drives timed out before any partition (start-up on a loaded machine); running it again")
    return d


def _split_run(
    work: Path,
    domain_id: int,
    local: str,
    remote: str,
    duration: float,
    initial: dict,
    partition_at: float | None,
    partition_s: float,
    rate: str | None = None,
    timeout: float = 120.0,
    logger_args: tuple = (),
    rate_at: float = 0.0,
    env: dict | None = None,
    burst: str = CONGESTION_BURST,
) -> dict:
    """One run: ``local`` nodes (with vehicle_sim, --no-timeline) on side a, ``remote`` (timeline) on side b.

    ``rate``: a tbf limit on both veth ends (congestion), from ``rate_at`` s of
    states at the drives on (0: from the start, discovery included). The veth
    counters are sampled every second, so the traffic is also known without the
    start-up's discovery burst (``steady_*``). A run under a rate limit whose
    dp-runs have not ended ``duration + 2.5 timeout`` s after the start is
    interrupted and reported, not raised: its drives' log is the result.
    """
    work.mkdir(parents=True, exist_ok=True)
    scenario = _scenario(work / "s.yaml", duration, initial)
    logfile = work / "drives.jsonl"
    samples = []
    with NetnsPair.create() as pair:
        if rate is not None and rate_at <= 0.0:
            pair.rate_limit(rate, burst=burst)
        counters0 = pair.link_counters(pair.a)
        # 120 s for any one graph event: discovery of ~100 endpoints across two namespaces can
        # take over 60 s on a loaded host (the control side then never sees the graph matched).
        common = ["--realtime", "--domain-id", domain_id, "--no-progress", "--force", "--timeout", timeout]
        base = dict(os.environ, **(env or {}))
        pair.start(pair.a, [sys.executable, LOGGER, logfile, *logger_args], domain_id, env=base)
        a = pair.start(
            pair.a,
            [BIN / "dp-run", scenario, *common, "--out", work / "a", "--nodes", local, "--no-timeline"],
            domain_id,
            env=base,
        )
        b = pair.start(
            pair.b, [BIN / "dp-run", scenario, *common, "--out", work / "b", "--nodes", remote], domain_id, env=base
        )
        down = up = limited_from = None
        if partition_at is not None:
            _wait_states(logfile, partition_at * 20, a, b)
            down, up = pair.partition(partition_s)
        if rate is not None and rate_at > 0.0:
            _wait_states(logfile, rate_at * 20, a, b)
            pair.rate_limit(rate, burst=burst)
            limited_from = time.time()
        deadline = time.monotonic() + duration + 2.5 * timeout
        while b.poll() is None and time.monotonic() < deadline:
            samples.append((time.time(), pair.link_counters(pair.a)))
            time.sleep(1.0)  # a sampling period, not a wait for an event
        unfinished = [p for p in (b, a) if p.poll() is None] if b.poll() is None else []
        for p in unfinished:
            p.send_signal(signal.SIGINT)
        _, err_b = b.communicate(timeout=60)
        _, err_a = a.communicate(timeout=60)  # the --no-timeline side ends on its own after the final step
        counters1 = pair.link_counters(pair.a)
    failed = a.returncode != 0 or b.returncode != 0
    if failed and rate is None:
        raise RuntimeError(f"split run failed: {a.returncode} {err_a[-500:]} / {b.returncode} {err_b[-500:]}")
    messages = _read(logfile)
    states = [m for m in messages if m["topic"] == "odom"]
    forces = [m for m in messages if m["topic"] == "force"]
    t = [m["t"] for m in states]
    if len(t) < 2:
        raise RuntimeError(
            f"split run never started ({len(t)} states at the drives): exits {a.returncode}, {b.returncode}; "
            f"{(err_b.strip().splitlines() or [''])[-1][:800]}"
        )
    iae = (
        sum(abs(m["n"] - SETPOINT["n"]) + abs(m["e"] - SETPOINT["e"]) for m in states if m["t"] >= t[0] + IAE_FROM_S)
        / 20.0
    )
    span = t[-1] - t[0]
    started = next((m["t"] for m in forces if any(f != 0.0 for f in m["force"])), t[0])
    out = {
        "iae_m_s": iae,
        "steps_per_s": (len(t) - 1) / span,
        "states": len(states),
        # bytes/s through side a's veth end over the run's span (discovery and start-up included)
        "a_tx_bytes_per_s": (counters1["tx_bytes"] - counters0["tx_bytes"]) / span,
        "a_rx_bytes_per_s": (counters1["rx_bytes"] - counters0["rx_bytes"]) / span,
        **_steady(samples, t[0] + STEADY_FROM_S, t[-1] - 1.0),
        # steps at 0 N on every drive after thrust first flowed (the drives' command timeout)
        "zero_thrust_steps": sum(1 for m in forces if m["t"] > started and all(f == 0.0 for f in m["force"])),
        "max_error_m": max(_error(m) for m in states if m["t"] >= t[0] + IAE_FROM_S),
        # drive time-outs before the partition (or in a run without one): a start-up on a loaded
        # machine that left the drives at 0 N makes the run's IAE incomparable
        "early_drive_timeouts": _drive_timeouts(work / "a" / "logs" / "vehicle_sim.log", down),
        "drive_timeouts": _drive_timeouts(work / "a" / "logs" / "vehicle_sim.log", None),
        "exit_codes": [a.returncode, b.returncode],
        "interrupted": len(unfinished) > 0,
        "limited_from_s": None if limited_from is None else limited_from - t[0],
        # under congestion a dp-run may fail (e.g. its recorder never got the states): why, in its last line
        "error": (err_b.strip().splitlines() or [""])[-1] if failed else "",
    }
    commands = [m for m in messages if m["topic"] == "command" and t[0] + IAE_FROM_S <= m["t"] <= t[-1]]
    if commands:
        ages = sorted(m["recv"] - m["t"] for m in commands)
        steps = round((t[-1] - t[0] - IAE_FROM_S) * 20)
        out["command_age_median_s"] = statistics.median(ages)
        out["command_age_p95_s"] = ages[min(len(ages) - 1, int(0.95 * len(ages)))]
        out["command_delivered_frac"] = min(1.0, len(commands) / steps) if steps > 0 else None
    if down is not None:
        zero = next((m for m in forces if down < m["t"] < up and all(f == 0.0 for f in m["force"])), None)
        out["zero_thrust_s"] = None if zero is None else zero["t"] - down
        back_thrust = next((m for m in forces if m["t"] > up and any(f != 0.0 for f in m["force"])), None)
        out["thrust_back_s"] = None if back_thrust is None else back_thrust["t"] - up
        worst = max((m for m in states if m["t"] > down), key=_error)
        back = next((m for m in states if m["t"] > worst["t"] and _error(m) <= BACK_M), None)
        out["recovery_s"] = None if back is None else back["t"] - up
        out["worst_drift_m"] = _error(worst)
    return out


def _wait_states(logfile: Path, count: float, *popens) -> None:
    """Until the drives' log holds more than ``count`` states (at most 120 s, or until a dp-run ends)."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and all(p.poll() is None for p in popens):
        if sum(1 for m in _read(logfile) if m["topic"] == "odom") > count:
            return
        time.sleep(0.1)


def _steady(samples: list, t0: float, t1: float) -> dict:
    """Bytes/s through side a's veth end between wall times ``t0`` and ``t1`` (no discovery burst in it)."""
    inside = [(t, c) for t, c in samples if t0 <= t <= t1]
    if len(inside) < 2:
        return {"steady_a_tx_bytes_per_s": None, "steady_a_rx_bytes_per_s": None}
    (ta, ca), (tb, cb) = inside[0], inside[-1]
    return {
        "steady_a_tx_bytes_per_s": (cb["tx_bytes"] - ca["tx_bytes"]) / (tb - ta),
        "steady_a_rx_bytes_per_s": (cb["rx_bytes"] - ca["rx_bytes"]) / (tb - ta),
    }


def run(res: dict, quick: bool, workdir: Path) -> None:
    try:
        NetnsPair.create().close()
    except Unavailable as exc:
        res["netns_skipped"] = str(exc)
        log(f"skipped: {exc}")
        return
    res["netns_errors"] = []
    for part in (_drive, _shore, _congestion):
        try:
            part(res, quick, workdir)
        except (
            RuntimeError,
            OSError,
            ValueError,
            subprocess.SubprocessError,
        ) as exc:  # one failed run must not lose the other figures
            res["netns_errors"].append(f"{part.__name__[1:]}: {exc}"[:2000])
            log(f"{part.__name__[1:]} failed: {exc}")


AT_SETPOINT = {"n": SETPOINT["n"], "e": SETPOINT["e"], "psi_deg": SETPOINT["psi_deg"]}


def _drive(res: dict, quick: bool, workdir: Path) -> None:
    at_setpoint = AT_SETPOINT
    drives = []
    for i in range(1 if quick else 3):
        d = _split_run(workdir / f"netns-drive-{i}", 60 + i, "vehicle_sim", CONTROL, 16.0, at_setpoint, 5.0, 2.0)
        log(f"drive cabinet run {i}: {d}")
        drives.append(d)
    for key in ("zero_thrust_s", "thrust_back_s", "recovery_s", "worst_drift_m"):
        values = [d[key] for d in drives if d.get(key) is not None]
        res[f"partition_drive_{key}"] = statistics.median(values) if values else None
    res["partition_drive_runs"] = len(drives)


def _shore(res: dict, quick: bool, workdir: Path) -> None:
    at_setpoint = AT_SETPOINT
    duration = 24.0
    res["partition_shore_discarded_runs"] = 0
    plain = []
    for i in range(3):
        d = _clean_run(
            res,
            f"vessel/shore run {i}",
            workdir / f"netns-shore-{i}",
            64 + i,
            VESSEL,
            SHORE,
            duration,
            at_setpoint,
            None,
            0.0,
        )
        log(f"vessel/shore run {i} without partition: {d}")
        plain.append(d)
    cut = _clean_run(
        res,
        "vessel/shore partition run",
        workdir / "netns-shore-cut",
        68,
        VESSEL,
        SHORE,
        duration,
        at_setpoint,
        8.0,
        10.0,
    )
    log(f"vessel/shore run with a 10 s partition: {cut}")
    iaes = [d["iae_m_s"] for d in plain]
    rates = [d["steps_per_s"] for d in plain]
    base = statistics.median(iaes)
    res["partition_shore_error_ratio"] = cut["iae_m_s"] / base
    res["partition_shore_error_ratio_spread"] = [min(iaes) / base, max(iaes) / base]
    res["partition_shore_iae_m_s"] = {"partition": cut["iae_m_s"], "no_partition": iaes}
    res["partition_shore_steps_per_s"] = {"partition": cut["steps_per_s"], "no_partition": rates}


def _congestion(res: dict, quick: bool, workdir: Path) -> None:
    """Drive-cabinet topology (the control loop crosses the link), holding station in a current.

    One run free, to size the traffic in steady state (no discovery burst), then
    one with a tbf rate of CONGESTION_SHARE of the busier direction's steady
    traffic. The drives' side logs the commands as the drives get them (their age
    on arrival) and no allocation (a drive cabinet would not ask for it).
    """
    at_setpoint = AT_SETPOINT
    logger = ("--commands", "--no-allocation")
    free = _split_run(
        workdir / "netns-congestion-free",
        69,
        "vehicle_sim",
        CONTROL,
        CONGESTION_S,
        at_setpoint,
        None,
        0.0,
        logger_args=logger,
    )
    busier = max(free["steady_a_tx_bytes_per_s"] or 0.0, free["steady_a_rx_bytes_per_s"] or 0.0)
    if busier <= 0.0:
        raise RuntimeError(f"congestion: the free run's steady traffic was not measured: {free}")
    rate_bit = int(busier * 8 * CONGESTION_SHARE)
    log(f"congestion: free run {free}; now at {rate_bit} bit/s")
    keys = (
        "steps_per_s",
        "iae_m_s",
        "max_error_m",
        "zero_thrust_steps",
        "drive_timeouts",
        "command_age_median_s",
        "command_age_p95_s",
        "command_delivered_frac",
        "steady_a_tx_bytes_per_s",
        "steady_a_rx_bytes_per_s",
    )
    res["congestion_tbf_bit_per_s"] = rate_bit
    res["congestion_tbf_burst"] = CONGESTION_BURST
    res["congestion_from_s"] = CONGESTION_FROM_S
    res["congestion_shallow_burst"] = SHALLOW_BURST
    res["congestion_free"] = {k: free.get(k) for k in keys}
    runs = {}
    for suffix, domain_id, env, burst, what in LIMITED_RUNS:
        run = runs[suffix] = _split_run(
            workdir / f"netns-congestion-tbf{suffix.replace('_', '-')}",
            domain_id,
            "vehicle_sim",
            CONTROL,
            CONGESTION_S,
            at_setpoint,
            None,
            0.0,
            rate=f"{rate_bit}bit",
            logger_args=logger,
            rate_at=CONGESTION_FROM_S,
            timeout=LIMITED_TIMEOUT_S,
            env=env,
            burst=burst,
        )
        log(f"congestion: tbf {rate_bit} bit/s, burst {burst}, {what}: {run}")
        res[f"congestion_limited{suffix}"] = {k: run.get(k) for k in (*keys, "exit_codes", "interrupted", "error")}
        res[f"congestion_error_ratio{suffix}"] = run["iae_m_s"] / free["iae_m_s"] if free["iae_m_s"] > 0 else None
    limited = runs[""]
    res["congestion_zero_thrust_steps"] = limited["zero_thrust_steps"]
    res["congestion_command_age_p95_s"] = limited.get("command_age_p95_s")
    res["congestion_command_delivered_frac"] = limited.get("command_delivered_frac")
