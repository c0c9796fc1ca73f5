"""The allocation methods' section of ``report.md``: the tables and findings of :mod:`dp_analysis.methods`, as markdown."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from dp_analysis.methods import (
    DEG,
    FAILURE,
    SAME_FORCE,
    SETTLE_HEADING_DEG,
    SETTLE_POS,
    Comparison,
    MethodRun,
    measures,
)
from dp_analysis.report_markdown import fmt_number
from dp_core.allocation import METHODS
from dp_core.metrics import AXES
from dp_core.rundata import RunData

# ---------------------------------------------------------------- markdown


def demand_text(d: dict) -> str:
    """The worst-direction case's reason, from :func:`dp_analysis.methods.first_demand`."""
    at = f"at the step (t = {d['t']:g} s) τ_uc = ({', '.join(f'{v:.0f}' for v in d['tau_uc'])}) (N, N, N m)"
    if d["gain"] is None:
        return f"Why this case: {at} is zero, so it has no direction to compare with where direct gains most."
    xn = ", ".join(f"{v:.2f}" for v in d["normalised"])
    return (
        f"Why this case: {at}, ({xn}) in authority units, lies {d['angle_deg']:.1f}° from a direction where direct "
        f"gains most ({d['worst_gain']:.3f}×); along τ_uc itself direct reaches {d['gain']:.3f} times "
        f"what scaled reaches. The step is half of experiment 1's, so the thrusters saturate for a "
        f"shorter part of the transient."
    )


def _six_text(six: dict) -> str:
    flat = six["volume_ratio"] < 1e-12
    text = (
        "scaled refuses this vehicle (one-way thrusters: "
        + ", ".join(six["one_way"])
        + "). Its scaled set "
        + (
            f"is flat (volume ratio {six['volume_ratio']:.1e} to the AMS): with both antiparallel jets in use, "
            "B† τ gives them forces of opposite signs, so one of them would have to pull"
            if flat
            else f"holds {100 * six['volume_ratio']:.1f} % of the AMS's volume"
        )
        + (
            ", and the worst-direction gain of direct over it is infinite."
            if not math.isfinite(six["worst_gain"])
            else f", worst-direction gain {six['worst_gain']:.3f}."
        )
    )
    full = [m for m, t in six["limited"].items() if t >= six["duration"] - 1e-9]
    if full:
        text += (
            f" A one-way thruster idling at 0 N sits at its lower limit, so 'time at a limit' is the whole run "
            f"({six['duration']:g} s) for {', '.join(full)}: for this vehicle that column says nothing."
        )
    return text


def _slice_name(axis: int, value: float) -> str:
    return (
        f"{('X', 'Y', 'N')[axis]} = {value:.3g} {('N', 'N', 'N m')[axis]}" if value else f"{('X', 'Y', 'N')[axis]} = 0"
    )


def _ref_text(mr: MethodRun) -> str:
    d = mr.reference_diff
    if not d:
        return "–"
    if d.get("first_step") is None:
        return "identical"
    return f"from step {d['first_step']}, rel. {d['first_rel']:.0e}, max \\|Δη\\| {fmt_number(d['max_eta'])}"


def _table(comp: Comparison, key: str, methods) -> list[str]:
    lines = [
        "| method | IAE n [m s] | IAE e [m s] | IAE ψ [deg s] | settling time [s] | time at a limit [s] | "
        "max direction error [deg] | max commanded force [N] | min α or s | graph vs reference | run |",
        "|---|" + "---|" * 10,
    ]
    for m in methods:
        mr = comp.runs[(key, m)]
        if not mr.ok:
            lines.append(f"| {m} | **not run**: {mr.error} |" + " – |" * 9)
            continue
        x = measures(mr)
        rel = Path(os.path.relpath(mr.out_dir, comp.out_dir.parent)).as_posix()
        where = f"`{rel}`" + (f" (run {comp.cases[key].paper_run} itself)" if mr.reused else "")
        lines.append(
            f"| {m} | {fmt_number(x['iae']['n'])} | {fmt_number(x['iae']['e'])} | {fmt_number(x['iae']['psi'] * DEG)} | "
            f"{fmt_number(x['settle']) if x['settle'] is not None else 'not settled'} | {fmt_number(x['limited_time'])} | "
            f"{fmt_number(x['max_direction_error_deg'])} | {fmt_number(x['max_force'], 5)} | {fmt_number(x['min_alpha'])} | "
            f"{_ref_text(mr)} | {where} |"
        )
    return lines


def _ratio_text(a: dict, b: dict) -> str:
    parts = []
    for ax, label in zip(AXES, ("n", "e", "ψ")):
        parts.append(f"{label} {a['iae'][ax] / b['iae'][ax]:.3f}" if b["iae"][ax] > 0 else f"{label} –")
    return ", ".join(parts)


def _max_force_diff(a: RunData, b: RunData) -> float:
    if a.u_cmd.shape != b.u_cmd.shape:
        return math.inf
    return float(np.nanmax(np.abs(a.u_cmd - b.u_cmd), initial=0.0))


def _findings(comp: Comparison, key: str, methods) -> list[str]:
    """What the numbers of one case show, in sentences computed from them."""
    ok = {m: comp.runs[(key, m)] for m in methods if comp.runs[(key, m)].ok}
    if not ok:
        return ["No run of this case completed."]
    x = {m: measures(mr) for m, mr in ok.items()}
    out = []
    best = []
    for ax, label, scale in zip(AXES, ("n", "e", "ψ"), (1.0, 1.0, DEG)):
        low = min(x[k]["iae"][ax] for k in x)
        ties = [k for k in x if x[k]["iae"][ax] <= low * (1.0 + 1e-9)]  # methods that give the same run
        best.append(f"{label}: {', '.join(ties)} ({fmt_number(low * scale)})")
    out.append("Lowest IAE per DOF — " + "; ".join(best) + ".")
    if "direct" in x and "scaled" in x:
        d, s = x["direct"], x["scaled"]
        diff = _max_force_diff(ok["direct"].run, ok["scaled"].run)
        if diff <= SAME_FORCE:
            out.append(
                f"direct and scaled command the same forces at every step (max |Δu| {diff:.1e} N): direct "
                f"gains nothing here, as it should where the scaled set equals the attainable set."
            )
        else:
            better = [lab for ax, lab in zip(AXES, ("n", "e", "ψ")) if d["iae"][ax] < s["iae"][ax]]
            worse = [lab for ax, lab in zip(AXES, ("n", "e", "ψ")) if d["iae"][ax] > s["iae"][ax]]
            settle = ""
            if d["settle"] is not None and s["settle"] is not None:
                settle = f"; it settles in {fmt_number(d['settle'])} s against {fmt_number(s['settle'])} s"
            out.append(
                f"direct over scaled, IAE ratio {_ratio_text(d, s)} (lower in {', '.join(better) or 'no DOF'}"
                f"{', higher in ' + ', '.join(worse) if worse else ''}){settle}; both keep the direction of "
                f"τ_uc (direction error {fmt_number(d['max_direction_error_deg'])}° and "
                f"{fmt_number(s['max_direction_error_deg'])}°); time at a limit {fmt_number(d['limited_time'])} s against "
                f"{fmt_number(s['limited_time'])} s."
            )
    for m in ("clipped", "qp"):
        if m not in x or "direct" not in x:
            continue
        c, d = x[m], x["direct"]
        wins = [
            f"{lab} ({fmt_number(c['iae'][ax] * sc, 4)} vs {fmt_number(d['iae'][ax] * sc, 4)})"
            for ax, lab, sc in zip(AXES, ("n", "e", "ψ"), (1.0, 1.0, DEG))
            if c["iae"][ax] < d["iae"][ax]
        ]
        losses = [
            f"{lab} ({fmt_number(c['iae'][ax] * sc, 4)} vs {fmt_number(d['iae'][ax] * sc, 4)})"
            for ax, lab, sc in zip(AXES, ("n", "e", "ψ"), (1.0, 1.0, DEG))
            if c["iae"][ax] > d["iae"][ax]
        ]
        if wins:
            out.append(
                f"{m} has a lower IAE than direct in {', '.join(wins)}, at the cost of direction: its τ_d "
                f"departs from τ_uc by up to {fmt_number(c['max_direction_error_deg'])}°"
                + (f", and it is worse in {', '.join(losses)}." if losses else ".")
            )
        elif c["max_direction_error_deg"] > 0:
            out.append(
                f"{m} is no better than direct in any DOF and turns τ_d away from τ_uc by up to "
                f"{fmt_number(c['max_direction_error_deg'])}°."
            )
    return out


def render(comp: Comparison, methods=tuple(METHODS), report_dir: Path | None = None) -> str:
    """The markdown section; figure links relative to ``report_dir`` (default: the comparison's parent)."""
    report_dir = Path(report_dir or comp.out_dir.parent)
    lines = [
        "",
        "## Allocation methods side by side",
        "",
        "The same closed loop through the node graph (dp-run, lock-step, recorded) with each allocation method "
        "(`allocation:` in the scenario): `scaled` is the paper's α on {τ : L ≤ B† τ ≤ U}, `clipped` clips "
        "B† τ_uc per thruster, `qp` is box-constrained least squares, `direct` scales τ_uc into the attainable "
        "set AMS = {B u : L ≤ u ≤ U}. For clipped and qp the column α shows the scale s of τ_d along τ_uc. "
        f"Settling time: after the last set-point change, the time after which |n|, |e| ≤ {SETTLE_POS:g} m and "
        f"|ψ| ≤ {SETTLE_HEADING_DEG:g}° hold to the end. Time at a limit: control steps with some commanded "
        "force at its limit, times dt. Direction error: the angle between τ_d and τ_uc after dividing each DOF "
        "by its authority (half the nominal AMS's extent along it). 'graph vs reference': the recorded run "
        "against the in-process reference simulation of the same scenario and method.",
        "",
    ]
    names = [_slice_name(a, v) for a, v in comp.slices]
    lines += [
        "### The attainable set against the scaled set",
        "",
        "| health | vol(scaled set) / vol(AMS) | worst-direction gain of direct over scaled | B square | "
        + " | ".join(f"area ratio at {n}" for n in names)
        + " |",
        "|---|---|---|---|" + "---|" * len(names),
    ]
    for label, g in comp.geometry.items():
        lines.append(
            f"| {label} | {g['volume_ratio']:.4f} | {g['worst_gain']:.4f} | {'yes' if g['square'] else 'no'} | "
            + " | ".join(f"{r:.4f}" for r in g["slice_ratios"])
            + " |"
        )
    lines.append("")
    nominal = comp.geometry.get("nominal")
    failed = next((g for label, g in comp.geometry.items() if label != "nominal"), None)
    if nominal:
        text = (
            f"Nominally the scaled set holds {100 * nominal['volume_ratio']:.1f} % of the attainable set's volume, "
            f"and along its worst direction direct allocation gives {nominal['worst_gain']:.3f} times the force "
            f"scaled gives."
        )
        if failed:
            text += (
                f" With {FAILURE} failed B is 3 × 3, the two sets coincide (ratio {failed['volume_ratio']:.4f}, "
                f"gain {failed['worst_gain']:.4f}), and direct can gain nothing."
            )
        r = nominal["slice_ratios"]
        text += (
            f" The slices at {names[0]} and {names[1]} keep {100 * r[0]:.1f} % and {100 * r[1]:.1f} % of the "
            f"attainable set's area: {'there the two sets coincide, ' if min(r[:2]) > 1 - 1e-9 else ''}"
            f"the loss lies in demands that combine surge, sway and yaw. At {names[2]}, the yaw level of a "
            f"vertex of the attainable set where scaled reaches least, the scaled set keeps {100 * r[2]:.1f} %."
        )
        lines += [text, ""]
    if "sets" in comp.figures:
        rel = Path(os.path.relpath(comp.figures["sets"], report_dir)).as_posix()
        lines += [
            f"![the AMS against the scaled set, slices at N = 0 and X = 0, nominal and with {FAILURE} failed]({rel})",
            "",
        ]
    for key, case in comp.cases.items():
        lines += [f"### {case.title} (`{comp.scenarios[key].name}`)", ""]
        if key == "worst" and comp.demand:
            d = comp.demand
            lines += [demand_text(d), ""]
        if key == "six" and comp.six:
            lines += [_six_text(comp.six), ""]
        lines += _table(comp, key, methods) + [""]
        lines += [f"- {s}" for s in _findings(comp, key, methods)] + [""]
        fig = comp.figures.get(f"alpha_{key}")
        if fig:
            rel = Path(os.path.relpath(fig, report_dir)).as_posix()
            lines += [f"![{comp.scenarios[key].name}: α per method]({rel})", ""]
    wall = [mr.wall_time for mr in comp.runs.values() if mr.wall_time is not None]
    reused = sorted({mr.reused for mr in comp.runs.values() if mr.reused})
    lines += [
        f"{len(wall)} graph runs for this section ({sum(wall):.1f} s of wall time)"
        + (f"; reused from the paper runs above: {', '.join(f'`{r}`' for r in reused)}." if reused else "."),
        "",
    ]
    return "\n".join(lines)
