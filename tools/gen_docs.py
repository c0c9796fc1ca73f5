#!/usr/bin/env python3
"""Write the generated pages of the docs into ``docs/generated/`` (git-ignored).

    tools/gen_docs.py [--results bench/results.json] [--paper runs/paper]

The pages are written with links relative to ``docs/``: ``docs/performance.md``
and ``docs/paper-results.md`` include them (``--8<--``), and MkDocs checks
every link of the result.

- ``performance.md``: every figure of ``bench/results.json`` that the docs
  show, beside its target (the targets are ``TARGETS`` of
  ``bench/run_bench.py``, read from its source). Nothing on the page is typed
  in: rerun ``make bench`` and ``make docs`` and it follows.
- ``paper-results.md``: ``runs/paper/report.md`` with its figures, when
  ``make run`` has written it; otherwise a page that says how to produce it.
- ``current-term.md``: experiment 1 simulated with the paper's model and with
  its ``dp_3dof`` twin (:mod:`dp_analysis.coupled_effect`), for the vehicle
  file reference.

``make docs`` runs this before MkDocs. Exit code 2 when the results file is
missing or names an absolute path (it is committed, and must not).
"""

from __future__ import annotations

import argparse
import ast
import json
import math
import re
import shutil
import sys
from pathlib import Path

from dp_analysis.coupled_effect import current_term_effect, markdown

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "generated"
#: The run whose M nu_c_dot effect the vehicle file reference shows: experiment 1, in its current.
CURRENT_TERM = "paper-1-nominal-aw.yaml"


def bench_targets(path: Path) -> list[tuple]:
    """``TARGETS`` of bench/run_bench.py, read without importing it (no ROS, no numpy needed)."""
    tree = ast.parse(path.read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "TARGETS" for t in node.targets):
            return ast.literal_eval(node.value)
    raise SystemExit(f"{path}: no TARGETS list")


def fmt(v, unit: str = "", digits: int = 3) -> str:
    """A number as the page shows it: three significant digits, thousands separated."""
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return f"{f'{v:,}'.replace(',', ' ')} {unit}".strip()
    if isinstance(v, float):
        if v == 0.0:
            text = "0"
        elif not math.isfinite(v):
            text = str(v)
        elif abs(v) < 1e-3:
            text = f"{v:.1e}"
        elif abs(v) >= 1e3:
            text = f"{v:,.0f}".replace(",", " ")
        else:
            text = f"{v:.{digits}g}"
    else:
        text = str(v)
    return f"{text} {unit}".strip()


def pct(v) -> str:
    return "n/a" if v is None else f"{100 * v:.1f} %"


def absolute_paths(obj, where: str = "") -> list[str]:
    """Where ``obj`` holds a string that starts like a path of this machine."""
    found = []
    if isinstance(obj, dict):
        for k, v in obj.items():
            found += absolute_paths(v, f"{where}/{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            found += absolute_paths(v, f"{where}[{i}]")
    elif isinstance(obj, str) and re.search(r"(^|[\s=:'\"])/(work|tmp|home|opt|root|usr|var)/", obj):
        found.append(where)
    return found


def table(header: tuple[str, ...], rows: list[tuple]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in rows]
    return lines + [""]


def performance_page(res: dict, targets: list[tuple]) -> str:
    g = res.get
    lines = [
        "# Performance",
        "",
        '!!! note "Generated"',
        "    This page is written by `tools/gen_docs.py` from `bench/results.json` at every `make docs`;",
        "    `make bench` measures it again (how: [the benchmark's README](bench.md)). A missed target is",
        "    reported here, never failed.",
        "",
    ]
    machine = g("machine") or {}
    lines += [
        f"Measured on {machine.get('nproc', '?')} CPU cores, Python {machine.get('python', '?')}, numpy "
        f"{machine.get('numpy', '?')}, rclpy {g('rclpy_version', '?')}"
        + (" (a `--quick` smoke run: small sizes)" if g("quick") else "")
        + f". Load average {fmt(g('loadavg_start'))} at the start of the last run and {fmt(g('loadavg_end'))} "
        "at its end: other work on the machine moves every figure, the graph's most.",
        "",
        "## Every target",
        "",
    ]
    rows = []
    for key, target, op, unit, label in targets:
        v = g(key)
        met = None if v is None else (v <= target if op == "<=" else v >= target)
        shown = pct(v) if key.endswith("_frac") else fmt(v, unit)
        goal = (f"{op} {100 * target:g} %" if key.endswith("_frac") else f"{op} {fmt(float(target), unit)}").strip()
        rows.append((label, f"`{key}`", shown, goal, {True: "yes", False: "**no**", None: "not run"}[met]))
    lines += table(("measure", "key", "value", "target", "met"), rows)

    lines += [
        "## Allocation",
        "",
        f"{fmt(g('alloc_n_tau'))} seeded demands τ per strategy ({pct(g('alloc_saturated_frac'))} of the first set "
        "saturate); per-call times are medians over interleaved batches.",
        "",
    ]
    lines += table(
        ("strategy", "nominal", "stern_port failed", "six-thruster vehicle"),
        [
            (
                m,
                fmt(g(f"alloc_{m}_us"), "µs"),
                fmt(g(f"alloc_{m}_us_stern_port"), "µs"),
                fmt(g(f"alloc_six_{m}_us"), "µs"),
            )
            for m in ("scaled", "clipped", "qp", "direct")
        ]
        + [
            (
                "the same α as an LP (HiGHS)",
                fmt(g("alloc_lp_us"), "µs"),
                fmt(g("alloc_lp_us_stern_port"), "µs"),
                fmt(g("alloc_six_lp_us"), "µs"),
            )
        ],
    )
    by_case = {
        k: (v.get("us_min_of_5") if isinstance(v, dict) else v) for k, v in (g("alloc_direct_us_by_case") or {}).items()
    }
    lines += [
        f"Direct allocation is {fmt(g('alloc_direct_lp_ratio'), '×')} faster than the LP "
        f"({fmt(g('alloc_direct_lp_ratio_stern_port'), '×')} with stern_port failed), and its α agrees with the "
        f"LP's to {fmt(g('alloc_direct_lp_alpha_max_abs_diff'))} "
        f"({fmt(g('alloc_direct_lp_alpha_max_abs_diff_stern_port'))} failed). "
        f"Of its demands {pct(g('alloc_outside_ams_frac'))} lie outside the attainable set and "
        f"{pct(g('alloc_outside_scaled_set_frac'))} outside the scaled set. Per case (fastest pass): "
        f"`B† τ` in the box {fmt(by_case.get('pinv_in_box'), 'µs')}, τ in the attainable set with `B† τ` outside "
        f"the box {fmt(by_case.get('in_ams_pinv_outside'), 'µs')}, τ outside the attainable set "
        f"{fmt(by_case.get('outside_ams'), 'µs')}. Batched: {fmt(g('alloc_direct_batch_per_s'), '/s')} "
        f"({fmt(g('alloc_direct_batch_per_s_stern_port'), '/s')} failed).",
        "",
        f"Against general QP solvers on the same demands: α + allocation {fmt(g('alloc_alpha_us'), 'µs')}; "
        f"qpsolvers with daqp {fmt(g('alloc_daqp_us'), 'µs')} ({fmt(g('alloc_daqp_ratio'), '×')} slower), with "
        f"quadprog {fmt(g('alloc_quadprog_us'), 'µs')} ({fmt(g('alloc_quadprog_ratio'), '×')}); the bare daqp "
        f"solver {fmt(g('alloc_daqp_direct_us'), 'µs')} ({fmt(g('alloc_daqp_direct_ratio'), '×')}). "
        f"Batch allocation: {fmt(g('alloc_batch_per_s'), '/s')}.",
        "",
        f"Azimuths (`{g('alloc_azimuth_vessel', '?')}`, qp with angle and force rate limits, "
        f"{g('alloc_azimuth_steps', '?')} steps): {fmt(g('alloc_azimuth_qp_us'), 'µs')} median, "
        f"{fmt(g('alloc_azimuth_qp_p99_us'), 'µs')} at the 99th percentile, in the least disturbed of the passes "
        f"(medians {g('alloc_azimuth_qp_us_passes', '?')} µs); the paper vehicle's qp in the same pass "
        f"{fmt(g('alloc_azimuth_fixed_qp_us'), 'µs')} ({fmt(g('alloc_azimuth_qp_ratio_to_fixed'), '×')}). "
        f"DAQP's own solve is {fmt(g('alloc_azimuth_qp_solver_us'), 'µs')} of it "
        f"({pct(g('alloc_azimuth_qp_solver_share'))} of the call's median); the rest is the Python that builds "
        "the problem and reads its answer. The SLSQP "
        f"reference on the nonlinear problem: {fmt(g('alloc_azimuth_nlp_us'), 'µs')} per step "
        f"({fmt(g('alloc_azimuth_nlp_ratio'), '×')} the qp), with the qp's objective at most "
        f"{pct(g('alloc_azimuth_objective_gap_max'))} above its optimum and its force error at most "
        f"{fmt(g('alloc_azimuth_force_error_gap_max'))} of the authority's norm above; "
        f"{g('alloc_azimuth_violations', '?')} steps broke a limit.",
        "",
        "The attainable and the scaled set (keys `ams_*`): volume of the scaled set over the attainable set's, "
        "and the gain of direct over scaled allocation in the worst direction.",
        "",
    ]
    masks = ["nominal", "bow_port", "bow_starboard", "stern_port", "stern_starboard"]
    lines += table(
        ("paper vehicle, failed", "volume ratio", "worst-direction gain"),
        [(m, fmt(g(f"ams_volume_ratio_{m}")), fmt(g(f"ams_worst_gain_{m}"))) for m in masks],
    )

    lines += [
        "## Simulation and capability",
        "",
    ]
    ident = g("identify_error_pct") or {}
    lines += table(
        ("measure", "value"),
        [
            (
                f"reference simulation ({g('ref_sim_substeps', '?')} RK4 substeps per step)",
                fmt(g("ref_sim_steps_per_s"), "steps/s"),
            ),
            (f"batch simulation, K = {g('batch_sim_K', '?')}", fmt(g("batch_sim_steps_per_s"), "steps/s")),
            ("static capability sweep", fmt(g("capability_static_s"), "s")),
            ("dynamic capability sweep", fmt(g("capability_dynamic_s"), "s")),
            (
                "identification, largest error of T_v, K_v, noise-free",
                fmt(ident.get("noise_free", g("identify_error_pct_noise_free")), "%"),
            ),
            (
                "identification, largest error, `--nav-noise`",
                fmt(ident.get("noisy", g("identify_error_pct_noisy")), "%"),
            ),
        ],
    )

    rss = g("node_rss_mb") or {}
    cpu = g("graph_cpu_per_step_us") or {}
    lines += [
        "## The graph and the recorder",
        "",
        f"Lock-step through `dp-run` (paper-1, {fmt(g('graph_steps'))} steps): "
        f"{fmt(g('graph_steps_per_s_events'), 'steps/s')} with the EventsExecutor, "
        f"{fmt(g('graph_steps_per_s_single'), 'steps/s')} with the SingleThreadedExecutor "
        f"({fmt(g('graph_real_time_factor'), '×')} real time). One publish → callback hop between two processes: "
        f"median {fmt(g('hop_latency_us_median'), 'µs')}, p99 {fmt(g('hop_latency_us_p99'), 'µs')}.",
        "",
    ]
    lines += table(
        ("node", "peak RSS", "CPU per step"),
        [(n, fmt(rss.get(n), "MB"), fmt(cpu.get(n), "µs")) for n in rss],
    )
    bd = g("step_breakdown_us") or {}
    if bd:
        lines += [
            f"A lock-step step of {fmt(bd.get('step_us'), 'µs')}: four hops {fmt(bd.get('hops_4x_median_us'), 'µs')} "
            f"(medians), callbacks on the critical path {fmt(bd.get('callbacks_on_path_us'), 'µs')}, deserialisation "
            f"{fmt(bd.get('deserialize_on_path_us'), 'µs')}, the rest {fmt(bd.get('rest_us'), 'µs')} (contention: all "
            f"processes together use {fmt(bd.get('cpu_all_processes_per_step_us'), 'µs')} of CPU per step, "
            f"{pct(bd.get('cpu_share_of_2_cores'))} of two cores).",
            "",
        ]
    lines += [
        f"**The recorder's cost on the lock-step rate** (`recorder_overhead_frac`, target ≤ 15 %): "
        f"{pct(g('recorder_overhead_frac_events'))} with the EventsExecutor "
        f"({fmt(g('graph_nodes_only_steps_per_s_events'), 'steps/s')} → "
        f"{fmt(g('graph_nodes_with_recorder_steps_per_s_events'), 'steps/s')}), "
        f"{pct(g('recorder_overhead_frac_single'))} with the SingleThreadedExecutor; with a core of its own "
        f"(the five nodes on one CPU, the recorder on another) {pct(g('recorder_overhead_frac_own_core'))} "
        f"({fmt(g('graph_one_core_steps_per_s'), 'steps/s')} → "
        f"{fmt(g('graph_one_core_with_recorder_own_core_steps_per_s'), 'steps/s')}). "
        f"The recorder uses {fmt(g('recorder_cpu_per_step_us_events'), 'µs')} of CPU per step and makes the publishers "
        f"use {fmt(g('recorder_extra_publisher_cpu_per_step_us_events'), 'µs')} more "
        f"({g('recorder_messages_per_step', '?')} recorded messages per step). Why the target is out of reach on "
        "two cores, and what is left: below.",
        "",
        "### Why the recorder's target is missed",
        "",
        "Each recorded message costs CPU in the publishing process as well as in the recorder: one more reliable "
        "reader to deliver to, its heartbeats and acknowledgements, and the executor's wake-up. The bag write itself "
        f"is a small part (the recorder's callback, stamp and MCAP write: median "
        f"{fmt((g('callback_us') or {}).get('recorder.write'), 'µs')} per message). The lock-step graph is CPU-bound "
        f"on two cores (all its processes use {fmt(bd.get('cpu_all_processes_per_step_us'), 'µs')} of CPU per step), "
        "so the recorder's work and the publishers' extra work come straight off the step rate.",
        "",
        "With a core of its own the recorder's own work leaves the critical path; what stays on it is the "
        "publishers' delivery to one more reliable reader. That is just above the target, and no setting of the "
        "project reaches it. The levers left are on the DDS side, and neither was tried: fewer acknowledgements for "
        "the recorder's readers (best-effort recording in lock-step would need a loss check that fails the run), or "
        "Fast DDS data sharing, which rmw_fastrtps switches off unless its QoS comes from XML.",
        "",
        "Lock-step runs wait for the recorder (`run_until` in chunks of 200 steps, each begun once the recorder is "
        "within 400 steps; events only once it holds every latched message), so on a loaded host the bag is "
        "complete at the cost of speed. Real time never waits for it.",
        "",
        f"Recorder throughput with zero loss: alone {fmt(g('recorder_alone_msgs_per_s'), 'msg/s')} "
        f"(the highest rate offered), inside `dp-run` at {fmt(g('recorder_graph_control_rate'), 'Hz')} "
        f"{fmt(g('recorder_graph_msgs_per_s'), 'msg/s')} (zero loss: {fmt(g('recorder_graph_zero_loss'))}; the graph's "
        "own rate limits it).",
        "",
    ]

    lines += ["## Reliability", ""]
    growth = {n: v.get("growth_mb") if isinstance(v, dict) else None for n, v in (g("soak_rss_mb") or {}).items()}
    lines += [
        f"**Soak** (`soak`): {fmt(g('soak_steps'))} lock-step steps through `dp-run` at "
        f"{fmt(g('soak_steps_per_s'), 'steps/s')}; steps lost or repeated on any per-step topic: "
        f"{fmt(g('soak_steps_lost_or_repeated'))}; bag complete: {fmt(g('soak_bag_complete'))}; largest RSS growth "
        f"from the first to the last quarter {fmt(g('soak_rss_growth_mb'), 'MB')}"
        + (
            " (" + ", ".join(f"{n} {fmt(v, 'MB')}" for n, v in growth.items() if v is not None) + ")"
            if any(v is not None for v in growth.values())
            else ""
        )
        + ".",
        "",
    ]
    if g("graph_start_cpu_s") is not None:
        lines += [
            "**Start-up** (`startup`): a `dp-run` of 2 s simulated (40 lock-step steps), from start to exit, "
            "nearly all of it bringing the graph up and down; medians of "
            f"{len((g('graph_start_runs') or {}).get('fork_server', []))} runs each, alternately. "
            f"Nodes forked from the fork server: {fmt(g('graph_start_cpu_s'), 'CPU-s')} and "
            f"{fmt(g('graph_start_wall_s'), 's')} of wall time; started with `python -m` (`DP_FORK_SERVER=0`): "
            f"{fmt(g('graph_start_cpu_s_no_fork_server'), 'CPU-s')} and {fmt(g('graph_start_wall_s_no_fork_server'), 's')} "
            f"({fmt(g('graph_start_cpu_ratio'), '×')} the CPU).",
            "",
        ]
    warm, cold = g("respawn_recovery_s") or {}, g("respawn_recovery_s_cold") or {}
    kills = g("respawn_kills_s") or {}
    if warm:
        lines += [
            "**Respawn** (`respawn`): SIGKILL of a node in a real-time run under `dp-run --respawn`, from the "
            "kill to `dp-run`'s *back*; medians of the kills (target ≤ 2 s for the slowest node). The warm "
            f"run's real-time factor: {fmt(g('respawn_real_time_factor'), '×')} (`respawn_real_time_factor`).",
            "",
        ]
        lines += table(
            ("node", "warm spare, median", "each kill", "`--cold-respawn`, median"),
            [
                (
                    n,
                    fmt(warm.get(n), "s"),
                    ", ".join(fmt(x) for x in (kills.get(n) or [])) or "—",
                    fmt(cold.get(n), "s"),
                )
                for n in warm
            ],
        )
    if g("fuzz_messages") is not None:
        lines += [
            f"**Fuzzing** (`fuzz`): {fmt(g('fuzz_messages'))} hostile messages and {fmt(g('fuzz_requests'))} service "
            f"requests ({fmt(g('fuzz_examples_per_target'))} examples per target) against a live real-time graph: "
            f"{fmt(g('fuzz_node_deaths'))} node deaths, {fmt(g('fuzz_limit_violations'))} forces outside the limits, "
            f"{fmt(g('fuzz_rejections_required'))} rejections required and {fmt(g('fuzz_rejections_counted'))} "
            f"counted (deficit {fmt(g('fuzz_rejection_deficit'))}), requests refused as required "
            f"{g('fuzz_requests_refused_as_required')}, and a set-point afterwards half closed in "
            f"{fmt(g('fuzz_setpoint_half_distance_s'), 's')}.",
            "",
        ]
    if g("partition_drive_zero_thrust_s") is not None:
        shore = g("partition_shore_iae_m_s") or {}
        spread = g("partition_shore_error_ratio_spread") or []
        lines += [
            "**Across hosts, the link failing** (`netns`, root only): the graph split over two network namespaces "
            "joined by one veth ([deployment](deployment.md)).",
            "",
        ]
        rows = [
            (
                "drive cabinet, 2 s partition: link down → 0 N at every drive",
                fmt(g("partition_drive_zero_thrust_s"), "s"),
                "timeout 0.5 s + one 0.05 s step",
            ),
            ("link up → thrust again", fmt(g("partition_drive_thrust_back_s"), "s"), ""),
            (
                "link up → within 0.1 m of the set-point",
                fmt(g("partition_drive_recovery_s"), "s"),
                f"worst drift {fmt(g('partition_drive_worst_drift_m'), 'm')}",
            ),
            (
                "vessel/shore, 10 s shore partition: position IAE over the median without",
                fmt(g("partition_shore_error_ratio")),
                ("spread without: " + "–".join(fmt(x) for x in spread)) if spread else "",
            ),
        ]
        if shore:
            without = shore.get("no_partition")
            without = without if isinstance(without, list) else [without]
            rows.append(
                (
                    "IAE with the partition; without it",
                    f"{fmt(shore.get('partition'), 'm s')}; " + ", ".join(fmt(x, "m s") for x in without),
                    "",
                )
            )
        lines += table(("measure", "value", "note"), rows)
        cong = [("free link", g("congestion_free"), None)]
        cong += [
            (
                f"best-effort control readers, {g('congestion_tbf_burst', '?')} bucket",
                g("congestion_limited"),
                g("congestion_error_ratio"),
            ),
            (
                f"reliable control readers, {g('congestion_tbf_burst', '?')} bucket",
                g("congestion_limited_reliable"),
                g("congestion_error_ratio_reliable"),
            ),
            (
                f"best-effort control readers, {g('congestion_shallow_burst', '?')} bucket",
                g("congestion_limited_shallow"),
                g("congestion_error_ratio_shallow"),
            ),
        ]
        lines += [
            f"Congestion: a `tbf` limit of {fmt(g('congestion_tbf_bit_per_s'), 'bit/s')} (half the busier direction's "
            f"steady traffic) on the drive-cabinet link from {fmt(g('congestion_from_s'), 's')} into the run.",
            "",
        ]
        lines += table(
            (
                "link",
                "IAE",
                "IAE / free",
                "largest error",
                "steps at 0 N",
                "command age, median",
                "steps with a command",
            ),
            [
                (
                    name,
                    fmt((d or {}).get("iae_m_s"), "m s"),
                    "—" if r is None else fmt(r),
                    fmt((d or {}).get("max_error_m"), "m"),
                    fmt((d or {}).get("zero_thrust_steps")),
                    fmt((d or {}).get("command_age_median_s"), "s"),
                    pct((d or {}).get("command_delivered_frac")),
                )
                for name, d, r in cong
            ],
        )

    lines += ["## Fault detection", ""]
    lines += table(
        ("measure", "value"),
        [
            (f"cases in the campaign (noise {fmt(g('fdi_noise_std_n'), 'N')})", fmt(g("fdi_cases"))),
            (
                "failed: fault → confirmed, median / p95",
                f"{fmt(g('fdi_latency_failed_s'), 's')} / {fmt(g('fdi_latency_failed_p95_s'), 's')}",
            ),
            (
                f"failed: observable ({fmt(g('fdi_observable_k_sigma'))} σ) → confirmed, median / p95",
                f"{fmt(g('fdi_latency_failed_from_observable_s'), 's')} / "
                f"{fmt(g('fdi_latency_failed_from_observable_p95_s'), 's')}",
            ),
            (
                "failed: time unobservable, p95 / max",
                f"{fmt(g('fdi_failed_unobservable_p95_s'), 's')} / {fmt(g('fdi_failed_unobservable_max_s'), 's')}",
            ),
            ("stuck: median / p95", f"{fmt(g('fdi_latency_stuck_s'), 's')} / {fmt(g('fdi_latency_stuck_p95_s'), 's')}"),
            ("degraded (e ≤ 0.5): median", fmt(g("fdi_latency_degraded_s"), "s")),
            (
                "efficiency estimate, median / largest error",
                f"{fmt(g('fdi_efficiency_error'))} / {fmt(g('fdi_efficiency_error_max'))}",
            ),
            ("isolation accuracy (thruster and kind)", pct(g("fdi_isolation_accuracy"))),
            ("failed and stuck faults missed", fmt(g("fdi_missed_failed_stuck"))),
            (f"false alarms in {fmt(g('fdi_fault_free_hours'), 'h')} fault-free", fmt(g("fdi_false_alarms"))),
            (
                f"motion only (no feedback, {fmt(g('fdi_motion_only_cases'))} cases): median / p95",
                f"{fmt(g('fdi_latency_motion_only_s'), 's')} / {fmt(g('fdi_latency_motion_only_p95_s'), 's')}",
            ),
            ("smallest loss of efficiency detected", fmt(g("fdi_smallest_loss_detected"))),
            (
                "steady hold: observable → confirmed, median / p95; → right kind, median",
                f"{fmt(g('fdi_latency_steady_s'), 's')} / {fmt(g('fdi_latency_steady_p95_s'), 's')}; "
                f"{fmt(g('fdi_latency_steady_kind_s'), 's')}",
            ),
            (
                "steady hold: distance from the set-point after the fault, median / largest",
                f"{fmt(g('fdi_steady_excursion_median_m'), 'm')} / {fmt(g('fdi_steady_excursion_max_m'), 'm')}",
            ),
            ("steady hold: observable faults missed", fmt(g("fdi_missed_steady"))),
            (
                f"steady hold: false alarms in {fmt(g('fdi_steady_fault_free_hours'), 'h')} fault-free",
                fmt(g("fdi_steady_false_alarms")),
            ),
        ],
    )
    return "\n".join(lines).rstrip() + "\n"


def paper_page(paper: Path, out: Path) -> str:
    report = paper / "report.md"
    head = [
        "# Paper runs: the last report",
        "",
    ]
    target = out / "paper-run"
    shutil.rmtree(target, ignore_errors=True)
    if not report.is_file():
        return "\n".join(
            head
            + [
                "No report yet: `runs/paper/report.md` does not exist in this checkout.",
                "",
                "`make run` writes it (the paper's four experiments through the node graph, the allocation methods "
                "compared, experiment 5 and the capability section, with figures); `make docs` then shows it here. "
                "What the report contains and how each verdict is computed: [the paper](paper.md).",
                "",
            ]
        )
    text = report.read_text()
    target.mkdir(parents=True)

    def link(m: re.Match) -> str:
        bang, label, href = m.group(1), m.group(2), m.group(3)
        if re.match(r"[a-z]+:", href) or href.startswith("#"):
            return m.group(0)
        src = (paper / href).resolve()
        if not src.is_file() or paper.resolve() not in src.parents:
            return label  # a target that is not in runs/paper: the text alone
        if src.suffix.lower() in (".png", ".svg", ".gif", ".jpg"):
            dst = target / src.relative_to(paper.resolve())
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst)
            return f"{bang}[{label}](generated/paper-run/{src.relative_to(paper.resolve()).as_posix()})"
        return f"`{href}`"

    body = re.sub(r"(!?)\[([^\]]*)\]\(([^)\s]+)\)", link, text)
    body = re.sub(r"^(#{1,5}) ", r"#\1 ", body, flags=re.M)  # under this page's own title
    return "\n".join(
        head
        + [
            '!!! note "Generated"',
            "    `runs/paper/report.md` as the last `make run` wrote it, copied here by `make docs` with its figures.",
            "",
            body,
        ]
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", type=Path, default=ROOT / "bench" / "results.json")
    parser.add_argument("--paper", type=Path, default=ROOT / "runs" / "paper")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    try:
        res = json.loads(args.results.read_text())
    except (OSError, ValueError) as exc:
        print(f"gen_docs: cannot read {args.results}: {exc}", file=sys.stderr)
        return 2
    bad = absolute_paths(res)
    if bad:
        print(f"gen_docs: {args.results} names machine paths at {', '.join(bad[:5])}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    targets = bench_targets(ROOT / "bench" / "run_bench.py")
    (args.out / "performance.md").write_text(performance_page(res, targets))
    (args.out / "paper-results.md").write_text(paper_page(args.paper, args.out))
    (args.out / "current-term.md").write_text(
        markdown(current_term_effect(ROOT / "config" / "scenarios" / CURRENT_TERM))
    )
    shown = args.out.relative_to(ROOT) if args.out.is_relative_to(ROOT) else args.out
    written = ", ".join(str(shown / name) for name in ("performance.md", "paper-results.md", "current-term.md"))
    print(f"gen_docs: wrote {written}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
