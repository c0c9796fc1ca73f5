"""``report.md`` of the paper's four experiments, as markdown: the tables, figures and verdicts of :mod:`dp_analysis.report`."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from dp_analysis.report import (
    DECAY_RATIO,
    DEG,
    EXTENDED_FACTOR,
    FIGURE_CAPTIONS,
    GROWTH_RATIO,
    HEADING_TOL_DEG,
    OVERSHOOT_FRAC,
    POS_TOL,
    SEVERE_IAE_RATIO,
    SEVERE_OVERSHOOT_FRAC,
    SLIGHT_IAE_RATIO,
    TITLES,
    RunResult,
    Sensitivity,
    Stability,
    Verdict,
)
from dp_core.metrics import AXES

# ---------------------------------------------------------------- markdown


def fmt_number(v: float | None, digits: int = 3) -> str:
    """A number for a report table: "–" for none or NaN, "∞" for an infinity, else ``digits`` figures."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if isinstance(v, float) and math.isinf(v):
        return "∞" if v > 0 else "−∞"
    if v == 0:
        return "0"
    if abs(v) >= 1e4 or abs(v) < 1e-3:
        return f"{v:.2e}"
    return f"{v:.{digits}g}"


def _scenario_lines(scenarios: dict[int, object]) -> list[str]:
    lines = []
    descr = {}
    for k, sc in sorted(scenarios.items()):
        sps = "; ".join(
            f"t = {sp.t:g} s: n {sp.eta[0]:g} m, e {sp.eta[1]:g} m, ψ {sp.eta[2] * DEG:g}°" for sp in sc.setpoints
        )
        faults = (
            "; ".join(
                f"t = {f.t:g} s: {f.thruster} {'failed' if f.failed else 'restored'}"
                f"{', accommodated' if f.accommodate else ''}"
                for f in sc.faults
            )
            or "none"
        )
        descr[k] = (sc.current.speed, round(sc.current.direction * DEG, 9), sps, sc.duration, sc.control_rate)
        lines.append(
            f"| {k} | `{sc.name}` | {'on' if sc.anti_windup else 'off (α ≡ 1)'} | {faults} | "
            f"{sc.duration:g} s at {sc.control_rate:g} Hz |"
        )
    head = ["| run | scenario | anti-windup | faults | duration |", "|---|---|---|---|---|"]
    any_sc = next(iter(scenarios.values()))
    same = len({d[:3] for d in descr.values()}) == 1
    intro = [
        f"Current (from the scenario files): {any_sc.current.speed:g} m/s flowing toward "
        f"{any_sc.current.direction * DEG:g}° (NED).",
        f"Set-points: {'; '.join(f't = {sp.t:g} s: n {sp.eta[0]:g} m, e {sp.eta[1]:g} m, ψ {sp.eta[2] * DEG:g}°' for sp in any_sc.setpoints)}.",
        (
            "The current and the set-points are identical in the four files."
            if same
            else "**The current or the set-points differ between the files** (see each scenario)."
        ),
        "",
    ]
    return intro + head + lines


def _run_table(results: dict[int, RunResult]) -> list[str]:
    head = (
        "| run | IAE n [m s] | IAE e [m s] | IAE ψ [deg s] | final error n / e [m], ψ [deg] | "
        "overshoot n / e [m], ψ [deg] | max commanded force [N] | max applied force [N] | limit violations | "
        "min α | saturated fraction | real-time factor |"
    )
    lines = [head, "|" + "---|" * 12]
    for k, res in sorted(results.items()):
        if not res.ok:
            lines.append(f"| {k} `{res.name}` | **failed** | " + " | ".join(["–"] * 10) + " |")
            continue
        s = res.summary
        fe, ov = s["final_error"], s["max_overshoot"]
        applied = float(np.nanmax(np.abs(res.run.u_applied), initial=0.0))
        rtf = s.get("real_time_factor")
        lines.append(
            f"| {k} `{res.name}` | {fmt_number(s['iae']['n'])} | {fmt_number(s['iae']['e'])} | {fmt_number(s['iae']['psi'] * DEG)} | "
            f"{fmt_number(fe['n'])} / {fmt_number(fe['e'])}, {fmt_number(fe['psi'] * DEG)} | "
            f"{fmt_number(ov['n'])} / {fmt_number(ov['e'])}, {fmt_number(ov['psi'] * DEG)} | "
            f"{fmt_number(max(s['max_abs_thrust'].values()), 6)} | {fmt_number(applied, 6)} | {s['thrust_limit_violations']} | "
            f"{fmt_number(s['min_alpha'])} | {fmt_number(s['saturated_fraction'])} | {fmt_number(rtf) if rtf is not None else '–'} |"
        )
    return lines


def _reference_table(results: dict[int, RunResult]) -> list[str]:
    rows = []
    for k, res in sorted(results.items()):
        if not res.ok or res.reference is None:
            continue
        diffs = [abs(res.summary["iae"][a] - res.reference["iae"][a]) for a in AXES]
        diffs += [abs(res.summary["final_error"][a] - res.reference["final_error"][a]) for a in AXES]
        d = res.reference_diff or {}
        if d.get("first_step") is None:
            first = "none: identical" if d else "–"
        else:
            first = f"step {d['first_step']} (t = {d['first_time']:g} s), relative {d['first_rel']:.1e}"
        rows.append(
            f"| {k} `{res.name}` | {fmt_number(res.reference['iae']['n'])} | {fmt_number(res.reference['iae']['e'])} | "
            f"{fmt_number(res.reference['iae']['psi'] * DEG)} | {max(diffs):.1e} | "
            f"{fmt_number(d.get('max_eta')) if d else '–'} | {first} | "
            f"{res.summary['thrust_limit_violations'] - res.reference['thrust_limit_violations']} |"
        )
    if not rows:
        return []
    return [
        "The same scenarios simulated in-process (`dp_core.simulation.simulate`, no ROS): the graph runs are "
        "meant to reproduce it step for step. Where the two depart, the first difference is given with its size "
        "relative to the signal: a relative size near 1e-16 is floating-point round-off (for example the heading "
        "set-point's round trip through a quaternion), which a sensitive run can then amplify.",
        "",
        "| run | reference IAE n [m s] | e [m s] | ψ [deg s] | max \\|graph − reference\\| of IAE and final error | "
        "max \\|Δη\\| over the run | first difference | Δ limit violations |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
    ]


def _stability_row(label: str, st: Stability) -> str:
    fe = st.final_error
    return (
        f"| {label} | {st.horizon:g} | {st.kind} | {fmt_number(fe['n'])} / {fmt_number(fe['e'])}, {fmt_number(fe['psi'] * DEG)} | "
        f"{fmt_number(st.middle)} | {fmt_number(st.last)} | {fmt_number(st.ratio)} | "
        f"{fmt_number(st.settle_time) if st.settle_time is not None else 'not settled'} |"
    )


def render(
    results: dict[int, RunResult],
    scenarios: dict[int, object],
    verdict_list: list[Verdict],
    *,
    out_dir: Path,
    wall_time: float,
    run4_graph: Stability | None = None,
    extended: Stability | None = None,
    sens: list[Sensitivity] | None = None,
) -> str:
    out_dir = Path(out_dir)
    lines = ["# The paper's four experiments (§4), through the node graph", ""]
    failed = [r for r in results.values() if not r.ok]
    if failed:
        lines += ["**Failed runs:** " + "; ".join(f"`{r.name}`: {r.error}" for r in failed), ""]
    lines += [
        f"Total wall time of the whole set (four graph runs, figures, reference simulations, this report): "
        f"**{wall_time:.1f} s**.",
        "",
    ]
    lines += ["## Scenarios", ""] + _scenario_lines(scenarios) + [""]
    lines += ["## Results", "", "ψ is shown in degrees; IAE is the integral of the absolute tracking error.", ""]
    lines += _run_table(results) + [""]
    ref = _reference_table(results)
    if ref:
        lines += ["### Reference simulation (in-process, not the graph)", ""] + ref + [""]
    lines += ["## The paper's claims", ""]
    for v in verdict_list:
        lines += [f"{v.claim}. **Paper: {v.paper}. Verdict: {v.outcome}.** {v.sentence}", ""]
    lines += [
        "### Criteria",
        "",
        f"- settled: final |n|, |e| ≤ {POS_TOL:g} m and |ψ| ≤ {HEADING_TOL_DEG:g}°;",
        f"- good performance: 0 commanded thruster forces outside [L, U], settled, overshoot ≤ "
        f"{100 * OVERSHOOT_FRAC:.0f} % of the step in every stepped DOF;",
        f"- severe degradation: IAE ratio to run 1 > {SEVERE_IAE_RATIO:g} in a DOF or overshoot > "
        f"{100 * SEVERE_OVERSHOOT_FRAC:.0f} % of the step, with limit violations > 0;",
        f"- slightly different: IAE ratio to run 1 within [{1 / SLIGHT_IAE_RATIO:.2f}, {SLIGHT_IAE_RATIO:g}] in every DOF;",
        f"- unstable: non-finite state, or not settled and E(t) = max_i |e_i| / step_i over the last third "
        f"after the last set-point change ≥ {DECAY_RATIO:g} × its maximum over the middle third "
        f"(> {GROWTH_RATIO:g}: growing); judged on the graph run and on the reference simulation over "
        f"{EXTENDED_FACTOR:g} × the run's duration; claim 4 agrees only if both are unstable.",
        "",
    ]
    if run4_graph is not None or extended is not None or sens:
        lines += [
            "### Claim 4: the evidence",
            "",
            "| what | horizon [s] | end state | final error n / e [m], ψ [deg] | max E middle third | "
            "max E last third | last / middle | within tolerance from t [s] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        if run4_graph is not None:
            lines.append(_stability_row("run 4, graph", run4_graph))
        if extended is not None:
            lines.append(_stability_row("run 4, reference simulation (in-process)", extended))
        for item in sens or []:
            lines.append(
                _stability_row(
                    f"reference simulation, current {item.current:g} m/s, step to n {item.step[0]:g} m, "
                    f"e {item.step[1]:g} m, ψ {item.step[2]:g}°",
                    item.stability,
                )
            )
        lines += [
            "",
            "The sensitivity rows are in-process reference simulations of experiment 4 (stern-port failed and "
            "accommodated, anti-windup off) with the step's n and e scaled and the current changed: whether "
            "the loop without anti-windup settles or not depends on the step and the current.",
            "",
        ]
    lines += ["## Figures", ""]
    for k, res in sorted(results.items()):
        lines += [f"### Run {k}: `{res.name}` ({TITLES.get(k, '')})", ""]
        if not res.figures:
            lines += ["No figures (the run failed or its bag could not be read).", ""]
        for name, path in res.figures.items():
            rel = os.path.relpath(path, out_dir)
            lines += [f"![{res.name}: {FIGURE_CAPTIONS.get(name, name)}]({Path(rel).as_posix()})", ""]
    lines += ["## Files", ""]
    for k, res in sorted(results.items()):
        rel = Path(os.path.relpath(res.out_dir, out_dir)).as_posix()
        lines.append(
            f"- run {k}: `{rel}/summary.json`, bag `{rel}/bag`, figures `{rel}/figures/`, log `{rel}/dp-run.log`"
        )
    lines.append("")
    return "\n".join(lines)


def write_report(path: Path, text: str) -> Path:
    path = Path(path)
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return path
