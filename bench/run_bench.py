"""``make bench``: every benchmark of the project in one run; writes ``bench/results.json`` and prints a table.

Sections (``--only a,b,...`` runs a subset and merges its keys into the
existing results file; ``--quick`` is a fast smoke run with small sizes, written
to ``bench/results-quick.json`` unless ``--out`` says otherwise):

- ``alloc``: α-scaling plus allocation per call (``Allocator.allocate``) on
  10 000 seeded random τ, by the paper's α on its symmetric limits
  (``alloc_alpha_us``) and by the general slab law on the same set and τ
  (``alloc_alpha_slab_us``), against a box-constrained QP on the same τ through
  ``qpsolvers`` (daqp; quadprog as a second point; daqp called directly as the
  solver's floor). The QP is

      min_u  ½ uᵀ W u + ½ ρ ‖B u − τ‖²   s.t.  L ≤ u ≤ U,   ρ = 1e6,

  i.e. ``P = W + ρ BᵀB``, ``q = −ρ Bᵀ τ``, with the vehicle's W (= I in the
  paper). When the pseudo-inverse solution ``B† τ`` lies inside the box, the
  QP's minimiser is ``(W + ρBᵀB)⁻¹ ρBᵀτ → B†τ`` (to O(1/ρ)); the largest
  ``|u_qp − u_alpha|`` over those τ is recorded as a sanity check. When it
  does not, the QP minimises the residual while α-scaling keeps the direction:
  different answers by design, not compared. P, the bounds and every q are
  built before timing; only the solve call per τ is timed.
- ``strategies``: the four allocation methods (scaled, clipped, qp, direct)
  and an LP (HiGHS) for direct allocation's α, on 10 000 τ of which half lie
  outside the attainable set, nominal and with stern_port failed; the volume
  ratio and worst-direction gain of direct over scaled per health mask, for
  this vehicle and the six-thruster one (``bench/strategies.py``).
- ``batch``: ``Allocator.allocate_batch`` on the same 10 000 τ.
- ``refsim``: ``dp_core.simulation.simulate`` on paper-1 (control steps/s).
- ``probes``: two facts about rclpy's EventsExecutor (idle CPU of ``spin()``;
  ``async def`` service callbacks).
- ``hop``: one publish→callback hop between two processes (``bench/pingpong.py``),
  under each executor.
- ``callbacks``: in-process CPU cost of each node's per-step callbacks and of
  (de)serialising each message type (``bench/callbacks.py``).
- ``graph``: ``dp-run`` on paper-1 (200 s at 20 Hz: 4000 lock-step steps, five
  node processes plus the recorder) with ``DP_EXECUTOR=single`` and ``events``;
  peak RSS (VmHWM) and CPU of every node process, polled from /proc.
- ``overhead``: the five nodes driven by ``bench/graph_driver.py``, timed
  segments alternately without and with the real recorder, under each
  ``DP_EXECUTOR``; ``recorder_overhead_frac`` is the one of the executor with
  the higher ``dp-run`` rate. Under ``events`` the recorder with its plain
  per-message path runs in the same driver (``recorder_before_*``).
- ``whatif``: the same driver with a change the nodes could make, measured
  before anyone makes it: the simulator on the EventsExecutor too, its
  ``run_until`` driven by a topic pair instead of the ``async def`` service
  (``bench/node_shim.py``).
- ``soak``: paper-1 stretched to 2 h simulated (144 000
  lock-step steps) through ``dp-run``: per-node RSS growth from the first to
  the last quarter, steps/s, every step once and in order in the bag
  (``bench_soak``; ``--quick``: 10 simulated minutes).
- ``startup``: ``dp-run`` on paper-1 shortened to 2 s, alternately with its nodes
  forked from the fork server and started with ``python -m``
  (``DP_FORK_SERVER=0``): CPU and wall time of each, medians
  (``bench/startup_bench.py``).
- ``respawn``: ``dp-run --realtime --respawn``, SIGKILL of the allocator, the
  controller and the fault manager, 3 rounds; from the kill to dp-run's
  "back" line, with warm spares and with ``--cold-respawn``
  (``bench/respawn_bench.py``).
- ``fuzz``: the fuzz campaign of ``test/graph/test_fuzz.py`` ten times larger
  (100 hypothesis examples per input topic and service, about 9 700 hostile
  messages and 400 requests) on one live real-time graph: ``fuzz_messages``,
  ``fuzz_node_deaths``, limit violations, rejections required and counted.
- ``recorder``: ``dp-run`` on a copy of paper-1 at 200 Hz for 20 s (zero-loss
  check against the bag) with the executor chosen above, and the recorder
  alone (``python -m dp_bringup.recorder`` under each ``DP_EXECUTOR``) fed by
  ``bench/recorder_blast.py`` at rising rates.

No timed assertions: every figure is reported with its target and whether it
was met. Child processes get loopback-only discovery and ROS domain ids from
41 to 70.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import numpy as np  # noqa: E402
from procfs import cpu_seconds, status_kb  # noqa: E402  (bench/ is on sys.path: this script's own directory)
from strategies import bench_strategies  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
PY = sys.executable
SCENARIO = ROOT / "config" / "scenarios" / "paper-1-nominal-aw.yaml"
SECTIONS = [
    "alloc",
    "strategies",
    "azimuth",
    "batch",
    "refsim",
    "probes",
    "hop",
    "callbacks",
    "graph",
    "overhead",
    "whatif",
    "recorder",
    "fdi",
    "fdi_steady",
    "sea",
    "capability",
    "soak",
    "startup",
    "respawn",
    "fuzz",
    "netns",
    "console",
]

#: ROS domain ids this benchmark may use, one per measurement.
DOMAINS = {
    "probe_async_single": 41,
    "probe_async_events": 42,
    "hop_single": 43,
    "hop_events": 44,
    "callbacks": 45,
    "graph_single": 46,
    "graph_events": 47,
    "graph_events_once": 48,
    "overhead_single": 49,
    "overhead_events": 57,
    "recorder_graph": 50,
    "recorder_blast_single": 51,
    "recorder_blast_events": 52,
    "probe_idle": 53,
    "probe_deliver": 54,
    "whatif_b": 55,
    "whatif_c": 56,
    "soak": 58,
    "respawn": 59,
    "fuzz": 60,
    "console": 61,
    "startup": 62,
}

#: (results key, target, comparison, unit, label) of every target.
TARGETS = [
    ("console_update_latency_ms_p95", 150.0, "<=", "ms", "console: odometry to the page, p95 at 20 Hz"),
    ("alloc_alpha_us", 3.0, "<=", "µs", "α + allocation per call"),
    ("alloc_daqp_ratio", 5.0, ">=", "×", "speed-up over daqp (daqp / α)"),
    ("alloc_alpha_slab_us", 3.0, "<=", "µs", "α by the general slab law + allocation per call"),
    ("alloc_batch_per_s", 1.0e6, ">=", "/s", "batch allocation"),
    ("alloc_direct_us", 5.0, "<=", "µs", "direct allocation per call"),
    ("alloc_direct_lp_ratio", 10.0, ">=", "×", "direct's speed-up over the LP (LP / direct)"),
    ("alloc_direct_lp_alpha_max_abs_diff", 1.0e-7, "<=", "", "direct's α against the LP's, max |Δ|"),
    ("alloc_azimuth_qp_us", 50.0, "<=", "µs", "qp with azimuths and rate limits (OSV), median per call"),
    ("alloc_azimuth_qp_p99_us", 200.0, "<=", "µs", "qp with azimuths (OSV), 99th percentile per call"),
    ("alloc_azimuth_violations", 0, "<=", "", "qp with azimuths: steps breaking a force, angle or rate limit"),
    ("ref_sim_steps_per_s", 2.0e4, ">=", "steps/s", "reference simulation"),
    ("graph_steps_per_s", 500.0, ">=", "steps/s", "lock-step graph (dp-run, 20 Hz)"),
    ("node_rss_mb_max", 100.0, "<=", "MB", "peak RSS of the largest node"),
    ("recorder_msgs_per_s", 5000.0, ">=", "msg/s", "recorder, zero loss"),
    ("recorder_overhead_frac", 0.15, "<=", "", "recorder's cost on the step rate"),
    ("fdi_latency_failed_s", 0.5, "<=", "s", "FDI: failed, median fault -> confirmed"),
    ("fdi_latency_failed_p95_s", 1.0, "<=", "s", "FDI: failed, 95th percentile"),
    ("fdi_latency_stuck_s", 1.5, "<=", "s", "FDI: stuck, median"),
    ("fdi_latency_degraded_s", 3.0, "<=", "s", "FDI: degraded (e <= 0.5), median"),
    ("fdi_efficiency_error", 0.05, "<=", "", "FDI: median |e_est - e|"),
    ("fdi_isolation_accuracy", 1.0, ">=", "", "FDI: right thruster and kind"),
    ("fdi_false_alarms_per_hour", 0.0, "<=", "/h", "FDI: false alarms, fault-free hours"),
    ("fdi_latency_motion_only_s", 5.0, "<=", "s", "FDI: failed, feedback absent, median"),
    ("fdi_missed_failed_stuck", 0, "<=", "", "FDI: failed and stuck faults missed"),
    ("fdi_latency_steady_s", 5.0, "<=", "s", "FDI: fault in a steady hold, median observable -> confirmed"),
    ("fdi_missed_steady", 0, "<=", "", "FDI: observable faults in a steady hold missed"),
    ("fdi_steady_false_alarms", 0, "<=", "", "FDI: false alarms, fault-free steady hold at 3 N noise"),
    ("batch_sim_steps_per_s", 5.0e5, ">=", "steps/s", "batch simulation, K = 1000 (scenario-steps)"),
    ("observer_lf_error_over_wave", 0.25, "<=", "", "passive observer: LF position error over the wave motion"),
    ("observer_lf_error_over_wave_ekf", 0.25, "<=", "", "EKF: LF position error over the wave motion"),
    ("observer_bias_error_frac", 0.05, "<=", "", "passive observer: bias error over the true load"),
    ("observer_bias_error_frac_ekf", 0.05, "<=", "", "EKF: bias error over the true load"),
    ("wave_filter_modulation_ratio", 10.0, ">=", "×", "thrust variation, pass-through over passive observer"),
    ("wave_filter_modulation_ratio_ekf", 10.0, ">=", "×", "thrust variation, pass-through over EKF"),
    ("observer_position_error_ratio", 1.2, "<=", "×", "position error std, passive observer over ideal"),
    ("observer_position_error_ratio_ekf", 1.2, "<=", "×", "position error std, EKF over ideal"),
    ("reference_rejection_s", 2.0, "<=", "s", "frozen or jumped GNSS to its rejection (passive)"),
    ("reference_rejection_s_ekf", 2.0, "<=", "s", "frozen or jumped GNSS to its rejection (EKF)"),
    ("observer_step_us", 50.0, "<=", "µs", "one navigation update (passive observer), median"),
    ("capability_static_s", 1.0, "<=", "s", "static capability, 10 deg x 5 masks x 4 methods"),
    ("capability_dynamic_s", 120.0, "<=", "s", "dynamic capability, 10 deg x 5 masks x scaled, direct"),
    ("identify_error_pct_noise_free", 1.0, "<=", "%", "identification, noise free, max |error| of T_v, K_v"),
    ("identify_error_pct_noisy", 5.0, "<=", "%", "identification, --nav-noise, max |error| of T_v, K_v"),
    (
        "soak_rss_growth_mb",
        10.0,
        "<=",
        "MB",
        "soak (2 h simulated, lock-step): largest node RSS growth, first -> last quarter",
    ),
    ("soak_steps_lost_or_repeated", 0, "<=", "", "soak: steps lost or repeated on any per-step topic of the bag"),
    ("respawn_recovery_s_max", 2.0, "<=", "s", "respawn: SIGKILL -> back, slowest node's median"),
    ("fuzz_node_deaths", 0, "<=", "", "fuzzing: node processes dead (dp-run counts as one)"),
    ("fuzz_limit_violations", 0, "<=", "", "fuzzing: forces outside the limits, failed thrusters off 0 N"),
    ("fuzz_rejection_deficit", 0, "<=", "", "fuzzing: required rejections not counted"),
    (
        "partition_drive_zero_thrust_s",
        0.55,
        "<=",
        "s",
        "drive-cabinet partition: link down -> 0 N (timeout 0.5 s + 1 step)",
    ),
]


# ====================================================================== helpers


def log(msg: str) -> None:
    print(f"[bench {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def median(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def child_env(domain_id: int, **extra) -> dict:
    """The environment of a child: our domain, loopback discovery; ``DP_EXECUTOR`` only when given."""
    env = dict(os.environ)
    env.pop("DP_EXECUTOR", None)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    env.update({k: str(v) for k, v in extra.items()})
    return env


def run_child(argv: list[str], env: dict, timeout: float, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    """Run a child in its own session; on a time-out end its process group (ours, by id)."""
    proc = subprocess.Popen(
        argv, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _end_group(proc)
        out, err = proc.communicate()
        return subprocess.CompletedProcess(argv, -9, out, (err or "") + f"\n[bench: timed out after {timeout:.0f} s]")
    return subprocess.CompletedProcess(argv, proc.returncode, out, err)


def _end_group(proc: subprocess.Popen) -> None:
    for sig, wait in ((signal.SIGINT, 10.0), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
        if proc.poll() is not None:
            return
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(wait)
        except subprocess.TimeoutExpired:
            continue


def last_line(text: str) -> str:
    lines = [ln for ln in (text or "").strip().splitlines() if ln.strip()]
    return lines[-1] if lines else ""


# ====================================================================== allocation


def random_taus(n: int, seed: int = 20240611) -> np.ndarray:
    """τ ~ N(0, diag(300 N, 300 N, 60 N m)²): a mix of feasible and saturating demands."""
    rng = np.random.default_rng(seed)
    return rng.normal(0.0, [300.0, 300.0, 60.0], size=(n, 3))


def bench_alloc(res: dict, quick: bool) -> None:
    """Per-call µs of α + allocation and of the QP solvers, measured interleaved.

    The τ are cut into chunks; each chunk is run through every method in turn,
    pass after pass, so that a slow moment of the (virtual) machine falls on
    all of them alike. Per-call µs of a method: the median over its batches
    (chunk time / chunk size). Ratios: the median over batches of the paired
    ratio (the same chunk, moments apart).
    """
    import qpsolvers

    from dp_core.config import load_vehicle

    vehicle = load_vehicle()
    allocator = vehicle.allocator()
    n = 2000 if quick else 10000
    chunk = 1000
    passes = 2 if quick else 3
    taus = random_taus(n)
    tau_list = [tuple(t) for t in taus.tolist()]
    allocate = allocator.allocate
    results = [allocate(tau) for tau in tau_list]
    u_alpha = np.array([r.u for r in results])
    alpha = np.array([r.alpha for r in results])
    feasible = alpha == 1.0
    res["alloc_n_tau"] = n
    res["alloc_saturated_frac"] = float(1.0 - feasible.mean())

    # The QP, built once: P, the bounds, and every q before any timing.
    B = allocator.B
    W = np.diag(vehicle.weights)
    rho = 1.0e6
    P = W + rho * B.T @ B
    L = np.array(vehicle.thrusters.L, dtype=float)
    U = np.array(vehicle.thrusters.U, dtype=float)
    qs = [-rho * (B.T @ t) for t in taus]
    res["alloc_qp_formulation"] = "min 1/2 u'Wu + 1/2 rho |Bu - tau|^2 s.t. L <= u <= U; W = diag(weights), rho = 1e6"
    res["alloc_qp_rho"] = rho
    solve_qp = qpsolvers.solve_qp
    from ctypes import c_int

    import daqp

    A0 = np.zeros((0, len(L)))
    sense = np.zeros(len(L), dtype=c_int)

    def run_alpha(lo, hi):
        for tau in tau_list[lo:hi]:
            allocate(tau)

    # The general slab law (any L <= 0 <= U, what limits other than the paper's symmetric ones take)
    # on the same configuration and tau, through the same Allocator.allocate as run_alpha.
    slab_allocator = vehicle.allocator()
    slab_allocator.strategy.allocate = slab_allocator.strategy.allocate_slabs
    allocate_slabs = slab_allocator.allocate

    def run_alpha_slab(lo, hi):
        for tau in tau_list[lo:hi]:
            allocate_slabs(tau)

    def run_qp(solver):
        def run(lo, hi):
            for q in qs[lo:hi]:
                solve_qp(P, q, lb=L, ub=U, solver=solver)

        return run

    def run_direct(lo, hi):
        for q in qs[lo:hi]:
            daqp.solve(P, q, A0, U, L, sense)

    methods = {
        "alpha": run_alpha,
        "alpha_slab": run_alpha_slab,
        "daqp": run_qp("daqp"),
        "quadprog": run_qp("quadprog"),
        "daqp_direct": run_direct,
    }
    per: dict[str, list[float]] = {m: [] for m in methods}
    for _ in range(passes):
        for lo in range(0, n, chunk):
            hi = min(n, lo + chunk)
            for m, fn in methods.items():
                t0 = time.perf_counter()
                fn(lo, hi)
                per[m].append((time.perf_counter() - t0) * 1e6 / (hi - lo))
    res["alloc_alpha_us"] = median(per["alpha"])
    res["alloc_alpha_slab_us"] = median(per["alpha_slab"])
    res["alloc_alpha_slab_daqp_ratio"] = median([q / a for q, a in zip(per["daqp"], per["alpha_slab"])])
    res["alloc_daqp_us"] = median(per["daqp"])
    res["alloc_quadprog_us"] = median(per["quadprog"])
    res["alloc_daqp_direct_us"] = median(per["daqp_direct"])
    res["alloc_batches"] = len(per["alpha"])
    res["alloc_batch_size"] = chunk
    for m in ("daqp", "quadprog", "daqp_direct"):
        res[f"alloc_{m}_ratio"] = median([q / a for q, a in zip(per[m], per["alpha"])])
        res[f"alloc_{m}_ratio_of_medians"] = res[f"alloc_{m}_us"] / res["alloc_alpha_us"]
    res["alloc_us_spread"] = {m: [min(v), max(v)] for m, v in per.items()}

    # Sanity: the QP's answer on the τ that α leaves unscaled equals B†τ (to O(1/ρ)).
    for solver in ("daqp", "quadprog"):
        sols = [solve_qp(P, q, lb=L, ub=U, solver=solver) for q in qs]
        res[f"alloc_{solver}_failed"] = sum(1 for u in sols if u is None)
        uq = np.array([u if u is not None else np.full(len(L), np.nan) for u in sols])
        diff = np.abs(uq[feasible] - u_alpha[feasible])
        res[f"alloc_{solver}_agreement_max_abs_n"] = float(np.nanmax(diff)) if feasible.any() else None
        res[f"alloc_{solver}_box_violation_max_n"] = float(np.nanmax(np.maximum(uq - U, L - uq).clip(min=0.0)))


def bench_batch(res: dict, quick: bool) -> None:
    from dp_core.config import load_vehicle

    allocator = load_vehicle().allocator()
    n = 2000 if quick else 10000
    taus = random_taus(n)
    allocator.allocate_batch(taus)  # warm-up
    rates = []
    for _ in range(5 if quick else 21):
        t0 = time.perf_counter()
        allocator.allocate_batch(taus)
        rates.append(n / (time.perf_counter() - t0))
    res["alloc_batch_per_s"] = median(rates)
    res["alloc_batch_n"] = n
    # The batch form agrees with the scalar one.
    alpha, u = allocator.allocate_batch(taus)
    scalar = np.array([allocator.allocate(tuple(t)).u for t in taus.tolist()])
    res["alloc_batch_vs_scalar_max_abs_n"] = float(np.max(np.abs(u - scalar)))


def bench_refsim(res: dict, quick: bool) -> None:
    from dp_core.config import load_scenario
    from dp_core.simulation import simulate

    scenario = load_scenario(SCENARIO)
    rates = []
    for _ in range(3 if quick else 5):
        t0 = time.perf_counter()
        run = simulate(scenario)
        rates.append(scenario.steps / (time.perf_counter() - t0))
    res["ref_sim_steps_per_s"] = median(rates)
    res["ref_sim_steps_per_s_runs"] = rates
    res["ref_sim_steps"] = scenario.steps
    res["ref_sim_substeps"] = scenario.sim_substeps
    res["ref_sim_rk4_steps_per_s"] = res["ref_sim_steps_per_s"] * scenario.sim_substeps
    assert len(run.t) == scenario.steps + 1


def bench_fdi(res: dict, quick: bool) -> None:
    """The detection campaign (bench/fdi_campaign.py), in-process, in worker processes."""
    import fdi_campaign

    t0 = time.perf_counter()
    res.update(fdi_campaign.run(quick))
    res["fdi_seconds"] = round(time.perf_counter() - t0, 1)


def bench_fdi_steady(res: dict, quick: bool) -> None:
    """The detection campaign's faults in a steady hold and fault-free holds (bench/fdi_campaign.py)."""
    import fdi_campaign

    t0 = time.perf_counter()
    res.update(fdi_campaign.run_steady(quick))
    res["fdi_steady_seconds"] = round(time.perf_counter() - t0, 1)


# ====================================================================== executor probes


def bench_fuzz(res: dict, quick: bool, workdir: Path) -> None:
    """The fuzz campaign of test/graph/test_fuzz.py, ten times larger (100 examples per target, 10 rounds).

    ``fuzz_messages``: hostile messages sent; ``fuzz_node_deaths``: node
    processes dead at the end, plus one if dp-run exited. Quick: the test's size.
    """
    sys.path.insert(0, str(ROOT / "test"))
    from graph import fuzzing  # noqa: E402  (the test's campaign, reused)
    from graph.helpers import Processes  # noqa: E402

    per_target, rounds = (10, 2) if quick else (100, 10)
    os.environ["ROS_DOMAIN_ID"] = str(DOMAINS["fuzz"])
    procs = Processes()
    try:
        r = fuzzing.run_graph_campaign(workdir, procs, DOMAINS["fuzz"], per_target, rounds, log=log)
    finally:
        leftovers = procs.reap()
    res["fuzz_examples_per_target"] = per_target
    res["fuzz_messages"] = r["messages"]
    res["fuzz_requests"] = r["requests"]
    res["fuzz_node_deaths"] = len(r["dead"]) + (1 if r["dp_run_exit"] is not None else 0)
    res["fuzz_limit_violations"] = len(r["limit_violations"])
    res["fuzz_rejections_required"] = sum(v["required"] for v in r["rejections"].values())
    res["fuzz_rejections_counted"] = sum(v["counted"] for v in r["rejections"].values())
    res["fuzz_rejection_deficit"] = sum(n - got for got, n in r["deficits"].values())
    res["fuzz_requests_refused_as_required"] = f"{r['refused_as_required']}/{r['must_refuse']}"
    res["fuzz_service_failures"] = len(r["service_failures"])
    res["fuzz_setpoint_answered"] = r["setpoint"].get("answered")
    res["fuzz_setpoint_half_distance_s"] = r["setpoint"].get("half_distance_s")
    res["fuzz_campaign_s"] = round(r["campaign_s"], 1)
    res["fuzz_aborted"] = r.get("aborted", "")
    res["fuzz_leftover_processes"] = len(leftovers)
    res["fuzz_rejections"] = r["rejections"]


def bench_probes(res: dict, quick: bool) -> None:
    secs = 1.0 if quick else 2.0
    idle = {}
    for loop in ("single", "events", "events_once"):
        cp = run_child(
            [PY, str(HERE / "executor_probe.py"), "idle", loop, str(secs / 2)], child_env(DOMAINS["probe_idle"]), 30
        )
        try:
            idle[loop] = json.loads(last_line(cp.stdout))["idle_cpu_frac"]
        except (ValueError, KeyError):
            idle[loop] = None
    res["executor_idle_cpu_frac"] = idle
    delivered = {}
    for loop in ("single", "events", "events_once"):
        env = child_env(DOMAINS["probe_deliver"])
        sub = subprocess.Popen(
            [PY, str(HERE / "executor_probe.py"), "deliver-sub", loop, "4"],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            start_new_session=True,
        )
        run_child([PY, str(HERE / "executor_probe.py"), "deliver-pub", "100", "3"], env, 30)
        try:
            s_out, _ = sub.communicate(timeout=15)
            delivered[loop] = json.loads(last_line(s_out))["received"]
        except (subprocess.TimeoutExpired, ValueError, KeyError):
            _end_group(sub)
            delivered[loop] = None
    res["executor_delivered_of_100"] = delivered
    asyncs = {}
    for loop in ("single", "events"):
        env = child_env(DOMAINS[f"probe_async_{loop}"])
        server = subprocess.Popen(
            [PY, str(HERE / "executor_probe.py"), "async-server", loop, "8"],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        cp = run_child([PY, str(HERE / "executor_probe.py"), "async-client", "5"], env, 30)
        _end_group(server)
        s_out, s_err = server.communicate()
        try:
            info = json.loads(last_line(cp.stdout))
        except ValueError:
            info = {"replied": False}
        err = [ln for ln in (s_err or "").splitlines() if "Error" in ln or "never awaited" in ln]
        asyncs[loop] = {"replied": bool(info.get("replied")), "server_errors": err[-3:]}
    res["executor_async_service"] = asyncs
    import importlib.metadata as md

    try:
        res["rclpy_version"] = md.version("ros-jazzy-rclpy")
    except md.PackageNotFoundError:
        res["rclpy_version"] = None


# ====================================================================== hop latency


def bench_hop(res: dict, quick: bool) -> None:
    count = 500 if quick else 3000
    per = {}
    for ex in ("single", "events"):
        env = child_env(DOMAINS[f"hop_{ex}"], DP_EXECUTOR=ex)
        out = Path(tempfile.mkstemp(prefix="dp-bench-hop-", suffix=".json")[1])
        echo = subprocess.Popen(
            [PY, str(HERE / "pingpong.py"), "echo", "--timeout", "60"],
            cwd=ROOT,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        cp = run_child(
            [PY, str(HERE / "pingpong.py"), "ping", "--count", str(count), "--out", str(out), "--timeout", "60"],
            env,
            90,
        )
        try:
            echo.wait(10)
        except subprocess.TimeoutExpired:
            _end_group(echo)
        echo.communicate()
        if cp.returncode != 0:
            per[ex] = {"error": last_line(cp.stderr)}
            continue
        data = json.loads(out.read_text())
        out.unlink()
        s = np.array(data["samples_us"])
        per[ex] = {
            "median_us": float(np.median(s)),
            "p99_us": float(np.percentile(s, 99)),
            "mean_us": float(s.mean()),
            "samples": int(s.size),
        }
    res["hop_latency"] = per
    base = per.get("single", {})
    res["hop_latency_us_median"] = base.get("median_us")
    res["hop_latency_us_p99"] = base.get("p99_us")
    res["hop_latency_message"] = (
        "geometry_msgs/WrenchStamped, QOS_STEP (reliable, transient-local, depth 100), publish() to callback entry"
    )


# ====================================================================== callbacks


def bench_callbacks(res: dict, quick: bool) -> None:
    out = Path(tempfile.mkstemp(prefix="dp-bench-cb-", suffix=".json")[1])
    cp = run_child(
        [
            PY,
            str(HERE / "callbacks.py"),
            "--scenario",
            str(SCENARIO),
            "--calls",
            "500" if quick else "3000",
            "--out",
            str(out),
        ],
        child_env(DOMAINS["callbacks"]),
        180,
    )
    if cp.returncode != 0:
        res["callbacks_error"] = last_line(cp.stderr)
        return
    data = json.loads(out.read_text())
    out.unlink()
    res["callback_us"] = data["callback_us"]
    res["callback_mean_us"] = data["callback_mean_us"]
    res["callback_part_us"] = data["part_us"]
    res["serialize_us"] = data["serialize_us"]
    res["deserialize_us"] = data["deserialize_us"]
    res["message_bytes"] = data["message_bytes"]
    res["recorder_messages_per_step"] = data["recorder_messages_per_step"]


# ====================================================================== graph (dp-run)

PROGRESS = re.compile(r"\]\s+([\d.]+)/([\d.]+) s")


def _proc_children(ppid: int) -> dict[int, str]:
    """pid -> node name of the children of ``ppid`` started as ``-m dp_sim.X`` / ``-m dp_control.X``."""
    found = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        pid = int(entry)
        try:
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            if int(fields[1]) != ppid:
                continue
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                argv = f.read().decode(errors="replace").split("\0")
        except (OSError, IndexError, ValueError):
            continue
        for i, arg in enumerate(argv[:-1]):
            if arg == "-m" and re.match(r"^dp_(sim|control)\.\w+$", argv[i + 1]):
                found[pid] = argv[i + 1].split(".", 1)[1]
    return found


def run_dp_run(
    scenario: Path,
    out: Path,
    domain_id: int,
    executor: str | None,
    node_timeout: float,
    wall_timeout: float,
    rss_series: dict | None = None,
    extra_args: tuple[str, ...] = (),
) -> dict:
    """``dp-run`` with RSS and CPU of every child polled from /proc every 0.5 s.

    ``executor`` None leaves ``DP_EXECUTOR`` unset (each node's own loop, as a user runs it).
    ``rss_series``, if given, gets ``{node: [(wall s, VmRSS kB), ...]}`` of every poll; the
    result's ``progress_marks`` are ``(sim time, wall s)`` of each progress line (same clock).
    """
    env = child_env(domain_id, **({} if executor is None else {"DP_EXECUTOR": executor}))
    argv = [
        PY,
        "-m",
        "dp_bringup.run",
        str(scenario),
        "--out",
        str(out),
        "--force",
        "--domain-id",
        str(domain_id),
        "--timeout",
        str(node_timeout),
        *extra_args,
    ]
    t_start = time.monotonic()
    proc = subprocess.Popen(
        argv, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    rss: dict[str, float] = {}
    names: dict[int, str] = {}
    marks: list[tuple[float, float, dict]] = []  # (sim time, wall, cpu per node) at each progress line
    lock = threading.Lock()
    stderr_lines: list[str] = []

    def cpu_snapshot() -> dict:
        with lock:
            pids = dict(names)
        return {name: cpu_seconds(pid) for pid, name in pids.items()}

    def read_stderr():
        for line in proc.stderr:
            stderr_lines.append(line)
            m = PROGRESS.search(line)
            if m:
                marks.append((float(m.group(1)), time.monotonic(), cpu_snapshot()))

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    stdout_chunks: list[str] = []
    out_reader = threading.Thread(target=lambda: stdout_chunks.append(proc.stdout.read()), daemon=True)
    out_reader.start()
    timed_out = False
    while proc.poll() is None:
        found = _proc_children(proc.pid)
        with lock:
            names.update(found)
        now = time.monotonic()
        for pid, name in found.items():
            hwm = status_kb(pid, "VmHWM")
            if hwm is not None:
                rss[name] = max(rss.get(name, 0.0), hwm / 1024.0)
            if rss_series is not None:
                kb = status_kb(pid, "VmRSS")
                if kb is not None:
                    rss_series.setdefault(name, []).append((now, kb))
        if rss_series is not None:  # dp-run itself: its runner node is a graph node too
            kb = status_kb(proc.pid, "VmRSS")
            if kb is not None:
                rss_series.setdefault("dp_run", []).append((now, kb))
        if time.monotonic() - t_start > wall_timeout:
            timed_out = True
            _end_group(proc)
            break
        time.sleep(0.5)
    proc.wait()
    reader.join(5)
    out_reader.join(5)
    result = {
        "rc": proc.returncode,
        "timed_out": timed_out,
        "rss_mb": rss,
        "process_wall_s": time.monotonic() - t_start,
        "stderr_tail": "".join(stderr_lines[-3:]).strip(),
        "progress_marks": [(m[0], m[1]) for m in marks],
    }
    summary = out / "summary.json"
    if proc.returncode == 0 and summary.is_file():
        s = json.loads(summary.read_text())
        result["summary"] = {k: s.get(k) for k in ("steps", "wall_time", "real_time_factor", "messages", "sim_time")}
        result["steps_per_s"] = s["steps"] / s["wall_time"]
    # Steady-state CPU per control step of every node, between the 10 % and 90 % progress lines.
    inner = [m for m in marks if 0.0 < m[0]]
    if len(inner) >= 2:
        (t1, w1, c1), (t2, w2, c2) = inner[0], inner[-2] if len(inner) > 2 else inner[-1]
        from dp_core.config import load_scenario

        rate = load_scenario(scenario).control_rate
        steps = (t2 - t1) * rate
        if steps > 0:
            result["cpu_per_step_us"] = {
                n: (c2[n] - c1[n]) * 1e6 / steps for n in c2 if c1.get(n) is not None and c2.get(n) is not None
            }
            result["steady_steps_per_s"] = steps / (w2 - w1) if w2 > w1 else None
    return result


def bench_graph(res: dict, quick: bool, workdir: Path) -> None:
    scenario = SCENARIO
    if quick:
        scenario = scaled_scenario(workdir / "quick-graph.yaml", control_rate=20.0, duration=30.0)
    runs = {}
    for ex in ("single", "events"):
        log(f"graph: dp-run with DP_EXECUTOR={ex}")
        # Bounded: with rclpy 7.1.6 an EventsExecutor.spin() graph delivers nothing (see the probes).
        runs[ex] = run_dp_run(
            scenario, workdir / f"graph-{ex}", DOMAINS[f"graph_{ex}"], ex, node_timeout=30.0, wall_timeout=180.0
        )
    res["graph_runs"] = {
        ex: {k: v for k, v in r.items() if k not in ("summary", "progress_marks")} for ex, r in runs.items()
    }
    res["graph_steps_per_s_single"] = runs["single"].get("steps_per_s")
    res["graph_steps_per_s_events"] = runs["events"].get("steps_per_s")
    if runs["events"].get("steps_per_s") is None:
        res["graph_events_error"] = runs["events"]["stderr_tail"] or f"exit code {runs['events']['rc']}"
    if runs["single"].get("steps_per_s") is None:
        res["graph_single_error"] = runs["single"]["stderr_tail"] or f"exit code {runs['single']['rc']}"
    candidates = {ex: r["steps_per_s"] for ex, r in runs.items() if r.get("steps_per_s")}
    if candidates:
        best = max(candidates, key=candidates.get)
        res["graph_steps_per_s"] = candidates[best]
        res["graph_executor_best"] = best
        best_run = runs[best]
        res["node_rss_mb"] = best_run["rss_mb"]
        res["graph_cpu_per_step_us"] = best_run.get("cpu_per_step_us")
        res["graph_real_time_factor"] = best_run["summary"]["real_time_factor"]
        res["graph_steps"] = best_run["summary"]["steps"]
        res["graph_wall_time_s"] = best_run["summary"]["wall_time"]
    else:
        res["graph_steps_per_s"] = None
        res["graph_executor_best"] = None
        res["node_rss_mb"] = runs["single"]["rss_mb"] or None
    if res.get("node_rss_mb"):
        res["node_rss_mb_max"] = max(res["node_rss_mb"].values())


def run_driver(
    workdir: Path,
    domain_id: int,
    steps: int,
    segments: int,
    recorder: str,
    loops: str = "",
    scenario: Path = SCENARIO,
    params: tuple[str, ...] = (),
    executor: str | None = None,
    compare_loop: str = "",
    cpus: str = "",
    driver_cpus: str = "",
) -> dict:
    """``bench/graph_driver.py``; ``executor`` sets ``DP_EXECUTOR`` for the nodes started as modules.

    ``cpus``: the driver's ``--cpus`` (nodes pinned with taskset); ``driver_cpus``: the driver's own.
    """
    out = workdir / "driver.json"
    workdir.mkdir(parents=True, exist_ok=True)
    pin = ["taskset", "-c", driver_cpus] if driver_cpus else []
    argv = [
        *pin,
        PY,
        str(HERE / "graph_driver.py"),
        "--scenario",
        str(scenario),
        "--workdir",
        str(workdir),
        "--domain-id",
        str(domain_id),
        "--steps",
        str(steps),
        "--segments",
        str(segments),
        "--recorder",
        recorder,
        "--out",
        str(out),
    ]
    if loops:
        argv += ["--loops", loops]
    if compare_loop:
        argv += ["--compare-loop", compare_loop]
    if cpus:
        argv += ["--cpus", cpus]
    for item in params:
        argv += ["--param", item]
    extra = {"DP_EXECUTOR": executor} if executor else {}
    argv += ["--timeout", "20"]
    cp = run_child(argv, child_env(domain_id, **extra), 300)
    if not out.is_file():
        return {"ok": False, "error": last_line(cp.stderr) or f"exit code {cp.returncode}"}
    return json.loads(out.read_text())


# ====================================================================== recorder overhead


def bench_overhead(res: dict, quick: bool, workdir: Path) -> None:
    """The recorder's cost on the step rate, under each executor; the headline is the chosen one's."""
    for ex in ("single", "events"):
        # Under events (the recorder's own loop) also the recorder with its plain per-message path
        # (node_shim.py recorder_before), in the same run: a comparison the machine's drift cannot fake.
        compare = "recorder_before" if ex == "events" else ""
        log(
            f"overhead: five nodes (DP_EXECUTOR={ex}), timed segments alternately without and with the recorder"
            + (" (and the recorder's plain per-message path)" if compare else "")
        )
        d = run_driver(
            workdir / f"overhead-{ex}",
            DOMAINS[f"overhead_{ex}"],
            steps=300 if quick else 1000,
            segments=(6 if quick else 12) if compare else (2 if quick else 6),
            recorder="alternate",
            executor=ex,
            compare_loop=compare,
        )
        res[f"overhead_driver_{ex}"] = d
        if d.get("ok") and d.get("median_none") and d.get("median_with"):
            res[f"graph_nodes_only_steps_per_s_{ex}"] = d["median_none"]
            res[f"graph_nodes_with_recorder_steps_per_s_{ex}"] = d["median_with"]
            res[f"recorder_overhead_frac_{ex}"] = 1.0 - d["median_with"] / d["median_none"]
            if d.get("median_with_drained"):
                res[f"recorder_overhead_frac_drained_{ex}"] = 1.0 - d["median_with_drained"] / d["median_none"]
            res[f"recorder_cpu_per_step_us_{ex}"] = d.get("recorder_cpu_per_step_us")
            by_mode = d.get("cpu_per_step_us_by_mode") or {}
            res[f"node_cpu_per_step_us_no_recorder_{ex}"] = by_mode.get("none", d.get("cpu_per_step_us"))
            res[f"node_cpu_per_step_us_with_recorder_{ex}"] = by_mode.get("with")
            if by_mode.get("none") and by_mode.get("with"):
                res[f"recorder_extra_publisher_cpu_per_step_us_{ex}"] = sum(
                    by_mode["with"][n] - by_mode["none"][n] for n in by_mode["none"] if n in by_mode["with"]
                )
            if d.get("median_before"):
                res[f"recorder_before_overhead_frac_{ex}"] = 1.0 - d["median_before"] / d["median_none"]
                res[f"recorder_before_cpu_per_step_us_{ex}"] = d.get("recorder_before_cpu_per_step_us")
                if by_mode.get("none") and by_mode.get("before"):
                    res[f"recorder_before_extra_publisher_cpu_per_step_us_{ex}"] = sum(
                        by_mode["before"][n] - by_mode["none"][n] for n in by_mode["none"] if n in by_mode["before"]
                    )
        else:
            res[f"recorder_overhead_frac_{ex}"] = None
            res[f"overhead_error_{ex}"] = d.get("error")
    chosen = res.get("graph_executor_best") or "single"
    if res.get(f"recorder_overhead_frac_{chosen}") is None:
        chosen = "single" if res.get("recorder_overhead_frac_single") is not None else "events"
    res["recorder_overhead_executor"] = chosen
    res["recorder_overhead_frac"] = res.get(f"recorder_overhead_frac_{chosen}")
    d = res[f"overhead_driver_{chosen}"]
    res["graph_nodes_only_steps_per_s"] = res.get(f"graph_nodes_only_steps_per_s_{chosen}")
    res["graph_nodes_with_recorder_steps_per_s"] = res.get(f"graph_nodes_with_recorder_steps_per_s_{chosen}")
    res["recorder_overhead_lost"] = sum(d.get("recorder_lost", []) or [0])
    res["recorder_cpu_per_step_us"] = res.get(f"recorder_cpu_per_step_us_{chosen}")
    res["node_cpu_per_step_us_no_recorder"] = res.get(f"node_cpu_per_step_us_no_recorder_{chosen}")
    _overhead_own_core(res, quick, workdir, chosen)


def _overhead_own_core(res: dict, quick: bool, workdir: Path, executor: str) -> None:
    """What the recorder costs when it has a core of its own: the graph on CPU 0, the recorder on CPU 1.

    A machine with more cores than the graph keeps busy gives the recorder one; this
    2-core machine can show it only with the graph on one core (both sides of the
    comparison alike). What is left is the publishers' extra work for one more reader.
    """
    if (os.cpu_count() or 1) < 2:
        res["recorder_overhead_frac_own_core"] = None
        res["recorder_overhead_own_core_note"] = "needs 2 CPUs"
        return
    graph = ";".join(f"{n}=0" for n in ("vehicle_sim", "navigation", "motion_controller", "allocator", "fault_manager"))
    log("overhead: the graph on CPU 0, the recorder on CPU 1 (a core of its own)")
    d = run_driver(
        workdir / "overhead-own-core",
        DOMAINS[f"overhead_{executor}"],
        steps=300 if quick else 1000,
        segments=2 if quick else 6,
        recorder="alternate",
        executor=executor,
        cpus=f"{graph};recorder=1",
        driver_cpus="0",
    )
    res["overhead_driver_own_core"] = d
    if d.get("ok") and d.get("median_none") and d.get("median_with"):
        res["graph_one_core_steps_per_s"] = d["median_none"]
        res["graph_one_core_with_recorder_own_core_steps_per_s"] = d["median_with"]
        res["recorder_overhead_frac_own_core"] = 1.0 - d["median_with"] / d["median_none"]
    else:
        res["recorder_overhead_frac_own_core"] = None
        res["overhead_error_own_core"] = d.get("error")


# ====================================================================== what-if


def bench_whatif(res: dict, quick: bool, workdir: Path) -> None:
    """The driver of ``overhead`` with a change a node could make, measured before anyone makes it.

    With ``DP_EXECUTOR=events`` every node whose callbacks are synchronous runs
    the EventsExecutor; the simulator cannot, because ``/dp/sim/run_until`` is
    an ``async def`` service (rclpy 7.1.6's EventsExecutor cannot run those).
    Here the simulator runs the EventsExecutor too, its lock-step pause driven
    by a topic pair instead of the service (``bench/node_shim.py``,
    ``events_topic_run_until``: a subclass; the stepping is the node's own);
    segments without and with the recorder, as in ``overhead``.
    """
    steps = 300 if quick else 1000
    log("what-if: the simulator on EventsExecutor too (topic-driven run_until); without/with the recorder")
    d = run_driver(
        workdir / "whatif-sim-events",
        DOMAINS["whatif_b"],
        steps=steps,
        segments=2 if quick else 6,
        recorder="alternate",
        loops="vehicle_sim=events_topic_run_until",
        executor="events",
    )
    res["whatif_sim_events"] = d
    res["whatif_sim_events_steps_per_s"] = d.get("median_none")
    res["whatif_sim_events_with_recorder_steps_per_s"] = d.get("median_with")
    if d.get("median_none") and d.get("median_with"):
        res["whatif_sim_events_recorder_overhead_frac"] = 1.0 - d["median_with"] / d["median_none"]
    res["whatif_sim_events_cpu_per_step_us"] = d.get("cpu_per_step_us_by_mode")


# ====================================================================== recorder throughput


def scaled_scenario(path: Path, control_rate: float, duration: float) -> Path:
    """A copy of paper-1 at another rate and length; set-point times scaled; config paths absolute."""
    import yaml

    data = yaml.safe_load(SCENARIO.read_text())
    scale = duration / float(data["duration"])
    data["name"] = f"{data['name']}-{control_rate:g}hz-{duration:g}s"
    data["control_rate"] = control_rate
    data["duration"] = duration
    for sp in data.get("setpoints", []):
        sp["t"] = round(float(sp["t"]) * scale, 9)
    data["vehicle"] = str((SCENARIO.parent / data["vehicle"]).resolve())
    data["controller"] = str((SCENARIO.parent / data["controller"]).resolve())
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _steps_in_bag(bag: Path, rate: float) -> dict[str, list[int]]:
    """``{topic: [step of each message in recorded order]}`` of every per-step and per-state topic."""
    from dp_analysis.analysis import iter_messages
    from dp_graph import names

    topics = {names.resolve(t, "") for t in (*names.PER_STEP_TOPICS, *names.PER_STATE_TOPICS)}
    steps: dict[str, list[int]] = {t: [] for t in topics}
    for topic, _t, msg in iter_messages(bag, topics):
        stamp = msg.clock if topic == names.CLOCK else msg.header.stamp
        steps[topic].append(round((stamp.sec + stamp.nanosec * 1e-9) * rate))
    return steps


def quarter_growth_mb(series: list[tuple[float, int]], start: float, end: float) -> dict | None:
    """Mean VmRSS of the first and the last quarter of the samples in ``[start, end]``, MB, and the growth."""
    inside = [kb for t, kb in series if start <= t <= end]
    q = len(inside) // 4
    if q < 2:
        return None
    first = sum(inside[:q]) / q / 1024.0
    last = sum(inside[-q:]) / q / 1024.0
    return {
        "first_quarter_mb": round(first, 2),
        "last_quarter_mb": round(last, 2),
        "growth_mb": round(last - first, 2),
        "samples": len(inside),
    }


def bench_soak(res: dict, quick: bool, workdir: Path) -> None:
    """The soak: paper-1 stretched to 2 h simulated (144 000 lock-step steps at 20 Hz) through dp-run.

    Each node's VmRSS is polled every 0.5 s; its growth is the mean of the last
    quarter of the samples taken while the simulator steps (from dp-run's first
    progress line to its last) minus the mean of the first quarter. The bag is
    read back: every per-step topic must hold steps 0 .. N-1 and every per-state
    topic 0 .. N, each once and in order. ``--quick``: 10 simulated minutes.
    """
    rate = 20.0
    duration = 600.0 if quick else 7200.0
    scenario = scaled_scenario(workdir / "soak.yaml", control_rate=rate, duration=duration)
    N = round(duration * rate)
    log(f"soak: dp-run, {N} lock-step steps ({duration:g} s simulated)")
    series: dict[str, list] = {}
    run = run_dp_run(
        scenario,
        workdir / "soak",
        DOMAINS["soak"],
        None,
        node_timeout=60.0,
        wall_timeout=600.0 + duration,
        rss_series=series,
    )
    res["soak_steps"] = N
    res["soak_rc"] = run["rc"]
    if run["rc"] != 0 or "summary" not in run:
        res["soak_error"] = run["stderr_tail"] or f"exit code {run['rc']}"
        for key in ("soak_rss_growth_mb", "soak_steps_per_s", "soak_steps_lost_or_repeated", "soak_bag_complete"):
            res[key] = None
        return
    res.pop("soak_error", None)
    res["soak_steps_per_s"] = run["steps_per_s"]
    res["soak_wall_s"] = run["summary"]["wall_time"]
    marks = run["progress_marks"]
    start, end = marks[0][1], marks[-1][1]
    per_node = {name: g for name, s in series.items() if (g := quarter_growth_mb(s, start, end)) is not None}
    res["soak_rss_mb"] = per_node
    res["soak_rss_growth_mb"] = max(g["growth_mb"] for g in per_node.values()) if per_node else None

    from dp_graph import names

    log("soak: reading the bag back")

    t0 = time.monotonic()
    steps = _steps_in_bag(workdir / "soak" / "bag", rate)
    bad = {}
    for topic, seen in steps.items():
        n = N + 1 if topic in {names.resolve(t, "") for t in names.PER_STATE_TOPICS} else N
        if seen != list(range(n)):
            distinct = set(seen)
            bad[topic] = {
                "messages": len(seen),
                "lost": len(set(range(n)) - distinct),
                "repeated": len(seen) - len(distinct),
                "in_order": seen == sorted(seen),
            }
    res["soak_bag_read_s"] = round(time.monotonic() - t0, 1)
    res["soak_bag_messages"] = {t: len(v) for t, v in sorted(steps.items())}
    res["soak_bag_defects"] = bad
    res["soak_steps_lost_or_repeated"] = sum(b["lost"] + b["repeated"] for b in bad.values())
    res["soak_bag_complete"] = not bad
    log(f"soak: {run['steps_per_s']:.0f} steps/s, RSS growth {res['soak_rss_growth_mb']} MB, bag complete {not bad}")


def bench_recorder(res: dict, quick: bool, workdir: Path) -> None:
    from dp_analysis.bag import PER_STATE_TOPICS, PER_STEP_TOPICS

    rate, duration = (200.0, 5.0) if quick else (200.0, 20.0)
    executor = res.get("graph_executor_best") or "single"
    res["recorder_executor"] = executor
    scenario = scaled_scenario(workdir / "recorder-scenario.yaml", rate, duration)
    log(f"recorder: dp-run at {rate:g} Hz for {duration:g} s, DP_EXECUTOR={executor}")
    r = run_dp_run(scenario, workdir / "recorder-graph", DOMAINS["recorder_graph"], executor, 60.0, 300.0)
    N = round(rate * duration)
    graph_rate = None
    if r.get("summary"):
        msgs = r["summary"]["messages"]
        expected = {t: N for t in PER_STEP_TOPICS} | {t: N + 1 for t in PER_STATE_TOPICS}
        lost = {t: n - msgs.get(t, 0) for t, n in expected.items() if msgs.get(t, 0) != n}
        total = sum(msgs.values())
        graph_rate = total / r["summary"]["wall_time"]
        res["recorder_graph_msgs_per_s"] = graph_rate
        res["recorder_graph_messages"] = total
        res["recorder_graph_zero_loss"] = not lost
        res["recorder_graph_mismatch"] = lost
        res["recorder_graph_steps_per_s"] = r["steps_per_s"]
        res["recorder_graph_cpu_per_step_us"] = r.get("cpu_per_step_us")
    else:
        res["recorder_graph_error"] = r["stderr_tail"]
    res["recorder_graph_control_rate"] = rate

    rates = "1000,2000,3000" if quick else "1000,2000,3000,4000,5000,6000,8000,10000,12000,15000,20000,25000,30000"
    alone = {}
    for ex in ("single", "events"):
        log(f"recorder: alone (python -m dp_bringup.recorder, DP_EXECUTOR={ex}), fed by a synthetic publisher")
        out = workdir / f"blast-{ex}.json"
        dom = DOMAINS[f"recorder_blast_{ex}"]
        argv = [
            PY,
            str(HERE / "recorder_blast.py"),
            "--workdir",
            str(workdir / f"blast-{ex}"),
            "--domain-id",
            str(dom),
            "--rates",
            rates,
            "--seconds",
            "1.5" if quick else "2.0",
            "--out",
            str(out),
        ]
        cp = run_child(argv, child_env(dom, DP_EXECUTOR=ex), 240)
        alone[ex] = json.loads(out.read_text()) if out.is_file() else {"ok": False, "error": last_line(cp.stderr)}
        # The bag read back must hold everything the recorder counted: what the bag
        # lacks against what was sent is at most what the levels found lost.
        levels_lost = sum(level["lost"] for level in alone[ex].get("levels", []))
        consistent = (
            alone[ex].get("ok") and alone[ex].get("bag_lost") is not None and alone[ex]["bag_lost"] <= levels_lost
        )
        alone[ex]["bag_consistent"] = bool(consistent)
        res[f"recorder_alone_msgs_per_s_{ex}"] = alone[ex].get("max_sustained_msgs_per_s") if consistent else None
        first_bad = next((lv for lv in alone[ex].get("levels", []) if not lv["sustained"]), None)
        res[f"recorder_alone_first_unsustained_{ex}"] = (
            {"rate": first_bad["rate"], "lost": first_bad["lost"], "catch_up_s": first_bad["catch_up_s"]}
            if first_bad
            else None
        )
    res["recorder_alone"] = alone
    best_alone = res.get(f"recorder_alone_msgs_per_s_{executor}")
    res["recorder_alone_msgs_per_s"] = best_alone
    options = []
    if graph_rate is not None and res.get("recorder_graph_zero_loss"):
        options.append(
            (
                graph_rate,
                f"dp-run at {rate:g} Hz, DP_EXECUTOR={executor}, over the real topics "
                "(messages in the bag / wall_time)",
            )
        )
    if best_alone:
        options.append(
            (
                best_alone,
                f"recorder alone (python -m dp_bringup.recorder, DP_EXECUTOR={executor}), synthetic raw "
                f"publisher on {len(alone[executor]['topics'])} real topics, highest rate with zero "
                "loss and caught up within 0.3 s",
            )
        )
    if options:
        best = max(options)
        res["recorder_msgs_per_s"] = best[0]
        res["recorder_msgs_per_s_method"] = best[1]
    else:
        res["recorder_msgs_per_s"] = None


# ====================================================================== breakdown

#: The per-step callbacks on the critical path sim -> nav -> controller -> allocator -> sim,
#: with the message type each one's executor deserialises first (navigation takes raw bytes).
CRITICAL_PATH = [
    ("vehicle_sim.on_command", "ThrusterCommand"),
    ("navigation.on_odom", None),
    ("motion_controller.on_odom", "Odometry"),
    ("allocator.on_tau_uc", "WrenchStamped"),
]
#: Node -> its per-step callbacks and the types they deserialise (all, on and off the path).
NODE_WORK = {
    "vehicle_sim": [("vehicle_sim.on_command", "ThrusterCommand")],
    "navigation": [("navigation.on_odom", None)],
    "motion_controller": [("motion_controller.on_odom", "Odometry"), ("motion_controller.on_tau_d", "WrenchStamped")],
    "allocator": [("allocator.on_tau_uc", "WrenchStamped")],
}


def breakdown(res: dict) -> None:
    """Where the time of one lock-step step goes, from the figures measured above, per executor."""
    cb, de = res.get("callback_us"), res.get("deserialize_us")
    if not (cb and de):
        return
    callbacks = sum(cb[name] for name, _ in CRITICAL_PATH)
    deser = sum(de[t] for _, t in CRITICAL_PATH if t)
    for ex in ("single", "events"):
        rate = res.get(f"graph_steps_per_s_{ex}")
        hop = (res.get("hop_latency") or {}).get(ex, {}).get("median_us")
        if not (rate and hop):
            continue
        step = 1e6 / rate
        hops = 4 * hop
        out = {
            "step_us": step,
            "hops_4x_median_us": hops,
            "callbacks_on_path_us": callbacks,
            "deserialize_on_path_us": deser,
            "rest_us": step - hops - callbacks - deser,
        }
        cpu = (res.get("graph_runs") or {}).get(ex, {}).get("cpu_per_step_us")
        if cpu:
            total = sum(v for v in cpu.values() if v is not None)
            out["cpu_all_processes_per_step_us"] = total
            out["cpu_share_of_2_cores"] = total / (2 * step)
        res[f"step_breakdown_us_{ex}"] = out
        # CPU per step of each node beyond its own callbacks and deserialisation: the
        # executor, rclpy and the DDS writer/reader work around every message.
        if cpu:
            over = {}
            for node, work in NODE_WORK.items():
                if cpu.get(node) is None:
                    continue
                useful = sum(cb[name] for name, _ in work) + sum(de[t] for _, t in work if t)
                over[node] = {
                    "cpu_per_step_us": cpu[node],
                    "callbacks_and_deserialize_us": useful,
                    "rest_us": cpu[node] - useful,
                }
            res[f"node_cpu_breakdown_us_{ex}"] = over
    best = res.get("graph_executor_best")
    if best and f"step_breakdown_us_{best}" in res:
        res["step_breakdown_us"] = res[f"step_breakdown_us_{best}"]


# ====================================================================== report


def targets(res: dict) -> dict:
    met = {}
    for key, target, op, _unit, _label in TARGETS:
        v = res.get(key)
        met[key] = None if v is None else (v <= target if op == "<=" else v >= target)
    return met


def fmt(v, unit=""):
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if v != 0.0 and abs(v) < 0.01:
            return f"{v:.2e}"
        if unit == "" and abs(v) < 10:
            return f"{v:.3f}"
        if abs(v) >= 1e5:
            return f"{v:,.0f}"
        return f"{v:.1f}" if abs(v) >= 10 else f"{v:.2f}"
    return str(v)


def table(res: dict) -> str:
    rows = [
        ("measure", "value", "target", "met"),
        ("executor with the higher graph rate [graph_executor_best]", str(res.get("graph_executor_best")), "", ""),
    ]
    met = res.get("targets_met", {})
    for key, target, op, unit, label in TARGETS:
        rows.append(
            (
                f"{label} [{key}]",
                f"{fmt(res.get(key), unit)} {unit}".strip(),
                f"{op} {fmt(float(target), unit)} {unit}".strip(),
                {True: "yes", False: "NO", None: "n/a"}[met.get(key)],
            )
        )
    extra = [
        ("daqp per call [alloc_daqp_us]", res.get("alloc_daqp_us"), "µs"),
        ("azimuth reference, SLSQP per step [alloc_azimuth_nlp_us]", res.get("alloc_azimuth_nlp_us"), "µs"),
        ("quadprog per call [alloc_quadprog_us]", res.get("alloc_quadprog_us"), "µs"),
        ("daqp direct, no qpsolvers [alloc_daqp_direct_us]", res.get("alloc_daqp_direct_us"), "µs"),
        ("quadprog / α [alloc_quadprog_ratio]", res.get("alloc_quadprog_ratio"), "×"),
        ("QP vs α on feasible τ [alloc_daqp_agreement_max_abs_n]", res.get("alloc_daqp_agreement_max_abs_n"), "N"),
        ("graph, DP_EXECUTOR=single [graph_steps_per_s_single]", res.get("graph_steps_per_s_single"), "steps/s"),
        ("graph, DP_EXECUTOR=events [graph_steps_per_s_events]", res.get("graph_steps_per_s_events"), "steps/s"),
        (
            "five nodes, no recorder, single [graph_nodes_only_steps_per_s_single]",
            res.get("graph_nodes_only_steps_per_s_single"),
            "steps/s",
        ),
        (
            "five nodes + recorder, single [graph_nodes_with_recorder_steps_per_s_single]",
            res.get("graph_nodes_with_recorder_steps_per_s_single"),
            "steps/s",
        ),
        ("recorder overhead, single [recorder_overhead_frac_single]", res.get("recorder_overhead_frac_single"), ""),
        (
            "five nodes, no recorder, events [graph_nodes_only_steps_per_s_events]",
            res.get("graph_nodes_only_steps_per_s_events"),
            "steps/s",
        ),
        (
            "five nodes + recorder, events [graph_nodes_with_recorder_steps_per_s_events]",
            res.get("graph_nodes_with_recorder_steps_per_s_events"),
            "steps/s",
        ),
        ("recorder overhead, events [recorder_overhead_frac_events]", res.get("recorder_overhead_frac_events"), ""),
        (
            "recorder overhead, events, until the bag holds it [recorder_overhead_frac_drained_events]",
            res.get("recorder_overhead_frac_drained_events"),
            "",
        ),
        (
            "the recorder's plain per-message path, same run [recorder_before_overhead_frac_events]",
            res.get("recorder_before_overhead_frac_events"),
            "",
        ),
        (
            "the recorder's plain per-message path, CPU per step [recorder_before_cpu_per_step_us_events]",
            res.get("recorder_before_cpu_per_step_us_events"),
            "µs",
        ),
        (
            "publishers' extra CPU per step, recorder now / before "
            "[recorder_(before_)extra_publisher_cpu_per_step_us_events]",
            f"{fmt(res.get('recorder_extra_publisher_cpu_per_step_us_events'), 'µs')} / "
            f"{fmt(res.get('recorder_before_extra_publisher_cpu_per_step_us_events'), 'µs')}",
            "µs",
        ),
        (
            "recorder CPU per step, single [recorder_cpu_per_step_us_single]",
            res.get("recorder_cpu_per_step_us_single"),
            "µs",
        ),
        (
            "recorder CPU per step, events [recorder_cpu_per_step_us_events]",
            res.get("recorder_cpu_per_step_us_events"),
            "µs",
        ),
        (
            "what-if: simulator on events too, no recorder [whatif_sim_events_steps_per_s]",
            res.get("whatif_sim_events_steps_per_s"),
            "steps/s",
        ),
        (
            "what-if: simulator on events too, + recorder [whatif_sim_events_with_recorder_steps_per_s]",
            res.get("whatif_sim_events_with_recorder_steps_per_s"),
            "steps/s",
        ),
        (
            "what-if: recorder overhead [whatif_sim_events_recorder_overhead_frac]",
            res.get("whatif_sim_events_recorder_overhead_frac"),
            "",
        ),
        ("hop latency median [hop_latency_us_median]", res.get("hop_latency_us_median"), "µs"),
        ("hop latency p99 [hop_latency_us_p99]", res.get("hop_latency_us_p99"), "µs"),
        ("recorder in dp-run at 200 Hz [recorder_graph_msgs_per_s]", res.get("recorder_graph_msgs_per_s"), "msg/s"),
        ("recorder in dp-run at 200 Hz, zero loss [recorder_graph_zero_loss]", res.get("recorder_graph_zero_loss"), ""),
        (
            "recorder alone, single [recorder_alone_msgs_per_s_single]",
            res.get("recorder_alone_msgs_per_s_single"),
            "msg/s",
        ),
        (
            "recorder alone, events [recorder_alone_msgs_per_s_events]",
            res.get("recorder_alone_msgs_per_s_events"),
            "msg/s",
        ),
    ]
    for label, v, unit in extra:
        rows.append((label, f"{fmt(v, unit)} {unit}".strip(), "", ""))
    if res.get("node_rss_mb"):
        for name, mb in sorted(res["node_rss_mb"].items()):
            rows.append((f"peak RSS {name} [node_rss_mb]", f"{mb:.1f} MB", "<= 100 MB", "yes" if mb <= 100 else "NO"))
    for group in ("callback_us", "serialize_us", "deserialize_us"):
        for name, v in (res.get(group) or {}).items():
            rows.append((f"{group} {name}", f"{v:.1f} µs", "", ""))
    for name, v in (res.get("graph_cpu_per_step_us") or {}).items():
        rows.append((f"CPU per step in dp-run: {name}", f"{v:.0f} µs", "", ""))
    for name, v in (res.get("respawn_recovery_s") or {}).items():
        cold = (res.get("respawn_recovery_s_cold") or {}).get(name)
        rows.append(
            (
                f"respawn: SIGKILL -> back, {name}, median (cold) [respawn_recovery_s]",
                f"{fmt(v, 's')} s ({fmt(cold, 's')} s)",
                "<= 2 s",
                "" if v is None else "yes" if v <= 2.0 else "NO",
            )
        )
    if res.get("soak_steps_per_s") is not None:
        rows.append(("soak: lock-step steps/s [soak_steps_per_s]", f"{fmt(res['soak_steps_per_s'])} steps/s", "", ""))
        rows.append(("soak: bag complete [soak_bag_complete]", fmt(res.get("soak_bag_complete")), "yes", ""))
    for name, g in sorted((res.get("soak_rss_mb") or {}).items()):
        rows.append(
            (
                f"soak: RSS growth {name} [soak_rss_mb]",
                f"{g['growth_mb']:+.2f} MB",
                "<= 10 MB",
                "yes" if g["growth_mb"] <= 10 else "NO",
            )
        )
    w = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = ["  ".join(c.ljust(w[i]) for i, c in enumerate(r)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * x for x in w))
    return "\n".join(lines)


def without_machine_paths(obj, workdir: Path | None = None):
    """``obj`` with every absolute path of this machine made relative.

    Paths under the repository become relative to it, paths under the bench's
    working directory (``workdir``, or any ``dp-bench-*`` temporary directory)
    relative to that directory; keys are kept. ``results.json`` is committed and
    shown in the docs, so it names no directory of the machine that wrote it.
    """
    prefixes = [re.escape(str(ROOT) + os.sep)]
    if workdir is not None:
        prefixes.append(re.escape(str(workdir) + os.sep))
    sep = re.escape(os.sep)
    prefixes.append(re.escape(tempfile.gettempdir() + os.sep) + r"dp-bench-[^" + sep + r"\s'\"]*" + sep)
    pattern = re.compile("|".join(prefixes))

    def clean(x):
        if isinstance(x, str):
            return pattern.sub("", x)
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        return x

    return clean(obj)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", help=f"comma-separated sections to run: {','.join(SECTIONS)}")
    parser.add_argument("--quick", action="store_true", help="a fast smoke run with small sizes")
    parser.add_argument(
        "--out", type=Path, help="results file (default bench/results.json; --quick: bench/results-quick.json)"
    )
    parser.add_argument("--keep", action="store_true", help="keep the working directory (bags, logs)")
    args = parser.parse_args(argv)
    sections = SECTIONS if not args.only else [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = [s for s in sections if s not in SECTIONS]
    if unknown:
        parser.error(f"unknown section(s) {unknown}; choose from {SECTIONS}")
    out = args.out or (HERE / ("results-quick.json" if args.quick else "results.json"))

    res: dict = {}
    if args.only and out.is_file():
        try:
            res = json.loads(out.read_text())  # a subset refreshes its own keys only
        except ValueError:
            res = {}
    workdir = Path(tempfile.mkdtemp(prefix="dp-bench-"))
    started = time.monotonic()
    res.setdefault("section_runs", {})
    res["machine"] = {
        "nproc": os.cpu_count(),
        "python": sys.version.split()[0],
        "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
        "numpy": np.__version__,
    }
    res["loadavg_start"] = os.getloadavg()[0]
    if res["loadavg_start"] > 1.0:
        log(
            f"warning: load average {res['loadavg_start']:.2f} before start: "
            "other work on this machine skews the figures"
        )
    fns = {
        "alloc": lambda: bench_alloc(res, args.quick),
        "strategies": lambda: bench_strategies(res, args.quick),
        "azimuth": lambda: __import__("azimuth_bench").run(res, args.quick),
        "batch": lambda: bench_batch(res, args.quick),
        "refsim": lambda: bench_refsim(res, args.quick),
        "probes": lambda: bench_probes(res, args.quick),
        "hop": lambda: bench_hop(res, args.quick),
        "callbacks": lambda: bench_callbacks(res, args.quick),
        "graph": lambda: bench_graph(res, args.quick, workdir),
        "overhead": lambda: bench_overhead(res, args.quick, workdir),
        "whatif": lambda: bench_whatif(res, args.quick, workdir),
        "recorder": lambda: bench_recorder(res, args.quick, workdir),
        "fdi": lambda: bench_fdi(res, args.quick),
        "fdi_steady": lambda: bench_fdi_steady(res, args.quick),
        "sea": lambda: __import__("sea_bench").run(res, args.quick),
        "capability": lambda: __import__("capability_bench").run(res, args.quick),
        "soak": lambda: bench_soak(res, args.quick, workdir),
        "startup": lambda: __import__("startup_bench").run(
            res, args.quick, workdir, DOMAINS["startup"], child_env, scaled_scenario
        ),
        "respawn": lambda: __import__("respawn_bench").run(res, args.quick, workdir, DOMAINS["respawn"]),
        "fuzz": lambda: bench_fuzz(res, args.quick, workdir),
        "netns": lambda: __import__("netns_bench").run(res, args.quick, workdir),
        "console": lambda: __import__("console_bench").run(res, args.quick),
    }
    try:
        for name in sections:
            log(f"section {name}")
            t0 = time.monotonic()
            fns[name]()
            res["section_runs"][name] = {
                "quick": args.quick,
                "seconds": round(time.monotonic() - t0, 1),
                "loadavg": round(os.getloadavg()[0], 2),
            }
    finally:
        if not args.keep:
            shutil.rmtree(workdir, ignore_errors=True)
        else:
            log(f"working directory kept: {workdir}")
    breakdown(res)
    res["loadavg_end"] = os.getloadavg()[0]
    res["bench_seconds"] = round(time.monotonic() - started, 1)
    res["targets_met"] = targets(res)
    res["quick"] = args.quick
    res = without_machine_paths(res, workdir)
    out.write_text(json.dumps(res, indent=2, default=float) + "\n")
    print(table(res))
    if res.get("recorder_msgs_per_s_method"):
        print(f"\nrecorder_msgs_per_s from: {res['recorder_msgs_per_s_method']}")
    if res.get("recorder_overhead_executor"):
        print(f"recorder_overhead_frac with DP_EXECUTOR={res['recorder_overhead_executor']}")
    print(f"load average: {res['loadavg_start']:.2f} at the start, {res['loadavg_end']:.2f} at the end")
    print(f"\nwrote {out} ({res['bench_seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
