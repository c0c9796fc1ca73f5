"""The fault-detection campaign of ``make bench`` (section ``fdi``), in-process on the reference loop.

Random single faults (every thruster, every kind, random times, set-point
steps, currents up to 0.5 m/s, feedback noise sigma = 2 N, the detector's
default parameters), motion-only failures (feedback absent), a sweep of small
losses of efficiency, faults injected during a steady hold (no set-point move,
or one move well after a thruster stuck at its hold force; feedback noise
2-3 N), and hours of fault-free operation with aggressive set-point changes and
in a steady hold. Every case is a seeded :class:`dp_core.simulation.ClosedLoop`
with the detector on, run in worker processes.

A fault is judged on the first detection (the thruster, the time of the first
accommodation) and on the last one of that thruster (the kind): a loss whose
kind was still open is confirmed provisionally as failed and refined later.
"""

from __future__ import annotations

import dataclasses
import math
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np

SIGMA = 2.0  # N, feedback noise of the campaign (the value)
KINDS = ("failed", "stuck", "degraded")


def _base():
    from dp_core.config import CONFIG_DIR, load_scenario

    return load_scenario(CONFIG_DIR / "scenarios" / "paper-1-nominal-aw.yaml")


def _scenario(
    rng, duration, fault=None, present=True, sp_every=(8.0, 12.0), first_sp=(3.0, 8.0), sigma=SIGMA, current=None
):
    from dp_core.config import Fault, Setpoint
    from dp_core.kinematics import as_transmitted
    from dp_core.plant import Feedback
    from dp_core.vehicle import Current

    base = _base()
    setpoints = [Setpoint(0.0, (0.0, 0.0, 0.0))]
    t = rng.uniform(*first_sp)
    while t < duration:
        setpoints.append(
            Setpoint(
                float(t),
                (
                    float(rng.uniform(-20, 20)),
                    float(rng.uniform(-20, 20)),
                    as_transmitted(float(rng.uniform(-math.pi, math.pi))),
                ),
            )
        )
        t += rng.uniform(*sp_every)
    if current is None:
        current = Current(float(rng.uniform(0.0, 0.5)), float(rng.uniform(-math.pi, math.pi)))
    faults = ()
    if fault is not None:
        kind, index, t_f, extra = fault
        names = base.vehicle.thrusters.names
        faults = (Fault(t_f, names[index], index, False, True, kind, extra.get("force"), extra.get("efficiency", 0.0)),)
    return dataclasses.replace(
        base,
        duration=duration,
        setpoints=tuple(setpoints),
        current=current,
        faults=faults,
        feedback=Feedback(present, sigma, int(rng.integers(0, 2**31 - 1))),
        fault_detection=True,
    )


#: A fault is *observable* from the first step on which the faulty thruster's clipped command
#: exceeds this many sigma of the feedback noise: before that, a thruster that gives nothing and
#: one that gives the near-zero force it was asked for cannot be told apart by any test.
OBSERVABLE_K_SIGMA = 3.0


def _run(scenario):
    from dp_core.simulation import ClosedLoop

    loop = ClosedLoop(scenario)
    loop.u_history = []
    loop.excursion_m = 0.0  # the largest horizontal distance from the set-point after the first fault (m)
    t_fault = scenario.faults[0].t if scenario.faults else math.inf
    for k in range(scenario.steps):
        allocation, _u, _h = loop.step()
        loop.u_history.append(allocation.u)
        if (k + 1) * scenario.dt >= t_fault:
            n, e, _ = loop.plant.eta
            loop.excursion_m = max(loop.excursion_m, math.hypot(n - loop.eta_ref[0], e - loop.eta_ref[1]))
    return loop


def _observable_step(loop, sc, index: int, k_f: int) -> int | None:
    """The first step >= k_f at which thruster ``index``'s clipped command exceeds OBSERVABLE_K_SIGMA sigma."""
    thr = sc.vehicle.thrusters
    x = np.clip(np.array([u[index] for u in loop.u_history[k_f:]]), thr.L[index], thr.U[index])
    big = np.flatnonzero(np.abs(x) > OBSERVABLE_K_SIGMA * SIGMA)
    return k_f + int(big[0]) if len(big) else None


def fault_case(args):
    """One random single fault; returns what was injected and what the detector found."""
    seed, kind, index, present, efficiency = args
    rng = np.random.default_rng(seed)
    t_f = float(rng.uniform(15.0, 40.0))
    extra = {}
    if kind == "stuck":
        extra["force"] = float(rng.choice([-1, 1]) * rng.uniform(20.0, 120.0))
    elif kind == "degraded":
        extra["efficiency"] = float(efficiency if efficiency is not None else rng.uniform(0.2, 0.8))
    sc = _scenario(rng, t_f + 30.0, (kind, index, t_f, extra), present)
    loop = _run(sc)
    k_f = sc.step_of(t_f)
    dets = [d for d in loop.detector.detections]
    first = dets[0] if dets else None
    last = [d for d in dets if d.index == first.index][-1] if first else None
    k_obs = _observable_step(loop, sc, index, k_f) if kind == "failed" else None
    return {
        "observable_after_s": (k_obs - k_f) * sc.dt if k_obs is not None else None,
        "latency_observable": (first.step - k_obs) * sc.dt if first is not None and k_obs is not None else None,
        "kind": kind,
        "index": index,
        "t_fault": t_f,
        "present": present,
        **extra,
        "detected": first is not None,
        "before_fault": bool(first is not None and first.step < k_f),
        "right": bool(first is not None and first.index == index and last.kind == kind and first.step >= k_f),
        "right_thruster": bool(first is not None and first.index == index),
        "found_kind": last.kind if first else None,
        "latency": (first.step - k_f) * sc.dt if first is not None else None,
        "provisional": bool(first is not None and first.provisional),
        "efficiency_est": last.efficiency if first else None,
        "force_est": last.force if first else None,
        "channel": first.channel if first else None,
        "detections": len(dets),
    }


def _faulty_force(kind, x, extra):
    """What a thruster with the fault gives for the clipped command ``x``."""
    if kind == "failed":
        return np.zeros_like(x)
    if kind == "stuck":
        return np.full_like(x, extra["force"])
    return extra["efficiency"] * x


def steady_case(args):
    """A fault during a steady hold at the origin: timed from the step at which it becomes observable.

    ``hold_stuck``: stuck at the force the thruster holds when it sticks (not observable), then one
    set-point move 5-10 s later. Observable: the first step at which the clipped command and what
    the faulty thruster gives differ by OBSERVABLE_K_SIGMA sigma (of the run's noise).
    """
    from dp_core.config import Setpoint
    from dp_core.vehicle import Current

    seed, kind, index = args
    rng = np.random.default_rng(seed)
    sigma = float(rng.uniform(2.0, 3.0))
    current = Current(float(rng.uniform(0.1, 0.5)), float(rng.uniform(-math.pi, math.pi)))
    t_f = float(rng.uniform(15.0, 30.0))
    base = _base()
    hold = (Setpoint(0.0, (0.0, 0.0, 0.0)),)
    extra = {}
    moves = hold
    if kind == "hold_stuck":
        # The force it holds at t_f: the fault-free loop's command then (deterministic: same seed, same noise).
        probe = dataclasses.replace(
            _scenario(np.random.default_rng(seed + 1), t_f + 1.0, None, True, sigma=sigma, current=current),
            setpoints=hold,
            fault_detection=False,
        )
        ref = _run(probe)
        thr = base.vehicle.thrusters
        extra["force"] = float(np.clip(ref.u_history[probe.step_of(t_f)][index], thr.L[index], thr.U[index]))
        t_move = t_f + float(rng.uniform(5.0, 10.0))
        moves = hold + (Setpoint(t_move, (float(rng.uniform(-8, 8)), float(rng.uniform(-8, 8)), 0.0)),)
        fault_kind = "stuck"
    elif kind == "stuck":
        extra["force"] = float(rng.choice([-1, 1]) * rng.uniform(20.0, 120.0))
        fault_kind = kind
    elif kind == "degraded":
        extra["efficiency"] = float(rng.uniform(0.2, 0.8))
        fault_kind = kind
    else:
        fault_kind = kind
    duration = t_f + 40.0
    sc = dataclasses.replace(
        _scenario(rng, duration, (fault_kind, index, t_f, extra), True, sigma=sigma, current=current),
        setpoints=moves,
    )
    loop = _run(sc)
    k_f = sc.step_of(t_f)
    thr = sc.vehicle.thrusters
    x = np.clip(np.array([u[index] for u in loop.u_history[k_f:]]), thr.L[index], thr.U[index])
    gap = np.abs(x - _faulty_force(fault_kind, x, extra))
    big = np.flatnonzero(gap > OBSERVABLE_K_SIGMA * sigma)
    k_obs = k_f + int(big[0]) if len(big) else None
    dets = loop.detector.detections
    first = dets[0] if dets else None
    last = [d for d in dets if d.index == first.index][-1] if first else None
    kind_step = next((d.step for d in dets if d.index == index and d.kind == last.kind), None) if first else None
    # Right: the thruster, and the kind (a stuck force below stuck_min_force is "nothing": failed).
    small = fault_kind == "stuck" and abs(extra["force"]) < loop.detector.params.stuck_min_force
    kinds = {fault_kind} | ({"failed"} if small else set())
    return {
        "kind": kind,
        "index": index,
        "sigma": sigma,
        **extra,
        "observable": k_obs is not None,
        "detected": first is not None,
        "before_fault": bool(first is not None and first.step < k_f),
        "right": bool(first is not None and first.index == index and last.kind in kinds and first.step >= k_f),
        "found_kind": last.kind if first else None,
        "provisional": bool(first is not None and first.provisional),
        "latency_observable": (first.step - k_obs) * sc.dt if first is not None and k_obs is not None else None,
        "latency_kind": (kind_step - k_obs) * sc.dt if kind_step is not None and k_obs is not None else None,
        "efficiency_est": last.efficiency if first else None,
        "excursion_m": loop.excursion_m,
    }


def free_case(args):
    """Fault-free operation: seconds simulated and the (false) detections; ``steady``: a hold, noise 3 N."""
    seed, duration, *steady = args
    rng = np.random.default_rng(seed)
    sc = _scenario(rng, duration, None, True, sp_every=(6.0, 20.0), first_sp=(2.0, 6.0))
    if steady and steady[0]:
        from dp_core.config import Setpoint

        sc = dataclasses.replace(
            _scenario(rng, duration, None, True, sigma=3.0), setpoints=(Setpoint(0.0, (0.0, 0.0, 0.0)),)
        )
    loop = _run(sc)
    return {
        "seconds": sc.duration,
        "false": [(d.step, d.index, d.kind, d.channel) for d in loop.detector.detections],
        "rejected": loop.detector.rejected,
    }


def run(quick: bool = False, workers: int | None = None) -> dict:
    """Random faults, motion-only cases, the efficiency sweep and the fault-free hours (``fdi``)."""
    workers = workers or max(1, os.cpu_count() or 1)
    per_kind = 8 if quick else 104  # x 3 kinds = 312 random faults, 78 per thruster
    motion = 8 if quick else 60
    sweep = (0.95, 0.9, 0.85, 0.8, 0.7)
    per_sweep = 4 if quick else 20
    free_runs, free_len = (4, 300.0) if quick else (60, 600.0)  # 60 x 10 min = 10 h
    cases = [(1000 + 10 * j + i, kind, j % 4, True, None) for i, kind in enumerate(KINDS) for j in range(per_kind)]
    motion_cases = [(50000 + j, "failed", j % 4, False, None) for j in range(motion)]
    sweep_cases = [
        (90000 + 100 * int(e * 100) + j, "degraded", j % 4, True, e) for e in sweep for j in range(per_sweep)
    ]
    with ProcessPoolExecutor(workers) as pool:
        faults = list(pool.map(fault_case, cases, chunksize=4))
        motions = list(pool.map(fault_case, motion_cases, chunksize=4))
        sweeps = list(pool.map(fault_case, sweep_cases, chunksize=4))
        free = list(pool.map(free_case, [(7000 + j, free_len) for j in range(free_runs)]))
    return summarise(faults, motions, sweeps, free, sweep)


def run_steady(quick: bool = False, workers: int | None = None) -> dict:
    """Faults injected during a steady hold, and fault-free holds at 3 N of noise (``fdi_steady``)."""
    workers = workers or max(1, os.cpu_count() or 1)
    free_len = 300.0 if quick else 600.0
    steady_per_kind = 4 if quick else 24  # x 4 kinds = 96 faults in a hold, 24 per thruster
    steady_free = 2 if quick else 12  # x 10 min = 2 h of healthy hold at 3 N of noise
    steady_kinds = ("failed", "stuck", "degraded", "hold_stuck")
    steady_cases = [
        (200000 + 100 * i + j, kind, j % 4) for i, kind in enumerate(steady_kinds) for j in range(steady_per_kind)
    ]
    with ProcessPoolExecutor(workers) as pool:
        steadies = list(pool.map(steady_case, steady_cases, chunksize=2))
        steady_free_runs = list(pool.map(free_case, [(8000 + j, free_len, True) for j in range(steady_free)]))
    return summarise_steady(steadies, steady_free_runs)


def _median(xs):
    xs = [x for x in xs if x is not None]
    return float(np.median(xs)) if xs else None


def summarise(faults, motions, sweeps, free, sweep) -> dict:
    res = {}
    by_kind = {k: [c for c in faults if c["kind"] == k] for k in KINDS}
    lat = {k: [c["latency"] for c in by_kind[k] if c["right"]] for k in KINDS}
    res["fdi_cases"] = len(faults)
    res["fdi_noise_std_n"] = SIGMA
    res["fdi_latency_failed_s"] = _median(lat["failed"])
    res["fdi_latency_failed_p95_s"] = float(np.percentile(lat["failed"], 95)) if lat["failed"] else None
    # Failed faults timed from the first step at which they are observable (the command above
    # OBSERVABLE_K_SIGMA sigma), beside the honest fault -> confirmed keys above; not a substitute.
    obs = [c["latency_observable"] for c in by_kind["failed"] if c["right"] and c.get("latency_observable") is not None]
    res["fdi_observable_k_sigma"] = OBSERVABLE_K_SIGMA
    res["fdi_latency_failed_from_observable_s"] = _median(obs)
    res["fdi_latency_failed_from_observable_p95_s"] = float(np.percentile(obs, 95)) if obs else None
    hidden = [c["observable_after_s"] for c in by_kind["failed"] if c.get("observable_after_s") is not None]
    res["fdi_failed_unobservable_p95_s"] = float(np.percentile(hidden, 95)) if hidden else None
    res["fdi_failed_unobservable_max_s"] = float(max(hidden)) if hidden else None
    res["fdi_latency_stuck_s"] = _median(lat["stuck"])
    res["fdi_latency_stuck_p95_s"] = float(np.percentile(lat["stuck"], 95)) if lat["stuck"] else None
    low = [c["latency"] for c in by_kind["degraded"] if c["right"] and c["efficiency"] <= 0.5]
    res["fdi_latency_degraded_s"] = _median(low)
    res["fdi_latency_degraded_all_s"] = _median(lat["degraded"])
    errs = [abs(c["efficiency_est"] - c["efficiency"]) for c in by_kind["degraded"] if c["right"]]
    res["fdi_efficiency_error"] = _median(errs)
    res["fdi_efficiency_error_max"] = float(max(errs)) if errs else None
    detected = [c for c in faults if c["detected"]]
    res["fdi_isolation_accuracy"] = (sum(c["right"] for c in detected) / len(detected)) if detected else None
    res["fdi_isolation_wrong"] = [
        {k: c[k] for k in ("kind", "index", "found_kind", "efficiency", "force", "latency", "before_fault") if k in c}
        for c in detected
        if not c["right"]
    ]
    res["fdi_missed"] = {k: sum(not c["detected"] for c in by_kind[k]) for k in KINDS}
    res["fdi_missed_failed_stuck"] = res["fdi_missed"]["failed"] + res["fdi_missed"]["stuck"]
    hours = sum(f["seconds"] for f in free) / 3600.0
    false = sum(len(f["false"]) for f in free)
    res["fdi_fault_free_hours"] = hours
    res["fdi_false_alarms"] = false
    res["fdi_false_alarms_per_hour"] = false / hours if hours else None
    res["fdi_false_alarm_examples"] = [f["false"][:3] for f in free if f["false"]][:5]
    mlat = [c["latency"] for c in motions if c["right"]]
    res["fdi_latency_motion_only_s"] = _median(mlat)
    res["fdi_latency_motion_only_p95_s"] = float(np.percentile(mlat, 95)) if mlat else None
    res["fdi_motion_only_cases"] = len(motions)
    res["fdi_motion_only_missed"] = sum(not c["detected"] for c in motions)
    res["fdi_motion_only_isolation_accuracy"] = sum(c["right"] for c in motions if c["detected"]) / max(
        1, sum(c["detected"] for c in motions)
    )
    rows = {}
    for e in sweep:
        cs = [c for c in sweeps if abs(c["efficiency"] - e) < 1e-9]
        rows[str(e)] = {
            "cases": len(cs),
            "detected_right": sum(c["right"] for c in cs),
            "detected_any": sum(c["detected"] for c in cs),
            "median_latency_s": _median([c["latency"] for c in cs if c["right"]]),
        }
    res["fdi_sweep"] = rows
    # The smallest loss L such that every swept loss >= L was found (right thruster and kind) in >= 95 % of cases.
    smallest = None
    for e in sorted(sweep):  # largest loss first
        if rows[str(e)]["detected_right"] < 0.95 * rows[str(e)]["cases"]:
            break
        smallest = round(1.0 - e, 3)
    res["fdi_smallest_loss_detected"] = smallest
    return res


def summarise_steady(cases, free) -> dict:
    """The keys of the faults injected during a steady hold (latencies from the fault becoming observable)."""
    res = {}
    seen = [c for c in cases if c["observable"]]
    lat = [c["latency_observable"] for c in seen if c["right"]]
    res["fdi_steady_cases"] = len(cases)
    res["fdi_steady_noise_std_n"] = [2.0, 3.0]
    res["fdi_steady_unobservable"] = sum(not c["observable"] for c in cases)
    res["fdi_latency_steady_s"] = _median(lat)
    res["fdi_latency_steady_p95_s"] = float(np.percentile(lat, 95)) if lat else None
    res["fdi_latency_steady_max_s"] = float(max(lat)) if lat else None
    res["fdi_latency_steady_kind_s"] = _median([c["latency_kind"] for c in seen if c["right"]])
    res["fdi_missed_steady"] = sum(not c["detected"] for c in seen)
    res["fdi_steady_by_kind"] = {
        k: {
            "cases": sum(c["kind"] == k for c in cases),
            "right": sum(c["right"] for c in cases if c["kind"] == k),
            "provisional_first": sum(c["provisional"] for c in cases if c["kind"] == k),
            "median_latency_s": _median([c["latency_observable"] for c in seen if c["kind"] == k and c["right"]]),
            "median_latency_kind_s": _median([c["latency_kind"] for c in seen if c["kind"] == k and c["right"]]),
        }
        for k in sorted({c["kind"] for c in cases})
    }
    res["fdi_steady_wrong"] = [
        {k: c.get(k) for k in ("kind", "index", "found_kind", "efficiency", "force", "sigma", "before_fault")}
        for c in cases
        if c["detected"] and not c["right"]
    ]
    errs = [abs(c["efficiency_est"] - c["efficiency"]) for c in cases if c["kind"] == "degraded" and c["right"]]
    res["fdi_steady_efficiency_error"] = _median(errs)
    # The position cost, in the holds without a set-point move: the largest distance from the
    # set-point after the fault; beside it, the cases first taken out provisionally.
    exc = [c["excursion_m"] for c in cases if c["observable"] and c["kind"] != "hold_stuck"]
    res["fdi_steady_excursion_median_m"] = _median(exc)
    res["fdi_steady_excursion_max_m"] = float(max(exc)) if exc else None
    prov = [c["excursion_m"] for c in cases if c["provisional"] and c["kind"] != "hold_stuck"]
    res["fdi_steady_excursion_provisional_max_m"] = float(max(prov)) if prov else None
    hours = sum(f["seconds"] for f in free) / 3600.0
    false = sum(len(f["false"]) for f in free)
    res["fdi_steady_fault_free_hours"] = hours
    res["fdi_steady_false_alarms"] = false
    res["fdi_steady_false_alarm_examples"] = [f["false"][:3] for f in free if f["false"]][:5]
    return res
