"""The allocation methods side by side in the same closed loop: a section of the paper report (issue 7).

Three cases, each run through the node graph (``dp-run``, lock-step,
recorded) once per method, the method chosen by the scenario's top-level
``allocation:`` key:

- ``exp1``: experiment 1 (nominal, anti-windup on);
- ``exp3``: experiment 3 (stern_port failed from t = 0 and accommodated);
- ``worst``: ``methods-worst-direction.yaml``, a step whose first demand
  points along the direction where the scaled set reaches only 2/3 of the
  attainable set (see that file);
- ``six``: ``methods-six-thrusters.yaml``, experiment 1's step on
  ``config/vehicle_six.yaml`` (scaled refuses it: one-way jets).

The ``scaled`` run of a paper experiment is that experiment's own run
(the same scenario with the vehicle file's default method), not run again.
Every graph run is also compared step by step with the in-process
reference simulation of the same scenario.

Measures per run: IAE per DOF; settling time (after the last set-point
change, the time after which ``|n|, |e| <= SETTLE_POS`` and
``|psi| <= SETTLE_HEADING_DEG`` hold to the end; "not settled" when they do
not hold at the end); time with a commanded force at a limit
(``limited_time``); the largest direction error between ``tau_d`` and
``tau_uc`` (authority-normalised, see the README); the largest commanded
force.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from dp_analysis.report import fmt_number
from dp_core.allocation import METHODS
from dp_core.allocation.ams import set_ratios, slice_area_ratio, worst_corner
from dp_core.config import CONFIG_DIR
from dp_core.metrics import AXES, tracking_error
from dp_core.rundata import RunData

SETTLE_POS = 0.5  # m, n and e
SETTLE_HEADING_DEG = 2.0  # deg
#: The failure whose allocation sets are drawn beside the nominal ones (experiment 3's).
FAILURE = "stern_port"
#: Two runs whose commanded forces differ by no more than this (N) are called identical.
SAME_FORCE = 1e-6
DEG = 180.0 / math.pi
#: The installed scenarios (the checkout's config/scenarios in a source tree).
DEFAULT_SCENARIO_DIR = CONFIG_DIR / "scenarios"


@dataclass(frozen=True)
class Case:
    key: str
    file: str
    title: str
    #: The paper run (1..4) that is this case with the vehicle file's method, reused for it.
    paper_run: int | None = None


CASES = (
    Case("exp1", "paper-1-nominal-aw.yaml", "experiment 1: nominal, anti-windup on", 1),
    Case("exp3", "paper-3-fault-aw.yaml", "experiment 3: stern_port failed from t = 0 and accommodated", 3),
    Case("worst", "methods-worst-direction.yaml", "case 3: a step along the direction where direct gains most"),
    Case(
        "six",
        "methods-six-thrusters.yaml",
        "case 4: the six-thruster vehicle (one-way jets, asymmetric mains), experiment 1's step",
    ),
)


@dataclass
class MethodRun:
    case: str
    method: str
    out_dir: Path
    run: RunData | None = None
    summary: dict | None = None
    error: str | None = None
    reused: str | None = None  # the paper run's name when reused
    wall_time: float | None = None
    reference_diff: dict | None = None

    @property
    def ok(self) -> bool:
        return self.error is None and self.run is not None


@dataclass
class Comparison:
    out_dir: Path
    cases: dict[str, Case]
    scenarios: dict[str, object]  # case key -> Scenario (the source file's)
    runs: dict[tuple[str, str], MethodRun] = field(default_factory=dict)
    geometry: dict[str, dict] = field(default_factory=dict)  # mask label -> ratios
    figures: dict[str, Path] = field(default_factory=dict)
    demand: dict | None = None  # the worst case's first demand against the worst direction
    slices: tuple = ()  # (axis, value) of each slice drawn and measured
    six: dict | None = None  # case 4's vehicle: its sets and one-way thrusters


# ---------------------------------------------------------------- measures


def settling_time(run: RunData, pos: float = SETTLE_POS, heading_deg: float = SETTLE_HEADING_DEG) -> float | None:
    """Seconds after the last set-point change until the error stays inside the band; None if outside at the end."""
    changes = np.flatnonzero(np.any(np.diff(run.eta_ref, axis=0) != 0, axis=1)) + 1
    k0 = int(changes[-1]) if len(changes) else 0
    final = np.abs(tracking_error(run.eta_ref[-1], run.eta[-1]))
    if final[0] > pos or final[1] > pos or final[2] * DEG > heading_deg:
        return None
    err = np.abs(tracking_error(run.eta_ref[k0:], run.eta[k0:-1]))
    outside = (err[:, 0] > pos) | (err[:, 1] > pos) | (err[:, 2] * DEG > heading_deg)
    idx = np.flatnonzero(outside)
    return float((idx[-1] + 1) * run.dt) if len(idx) else 0.0


def measures(mr: MethodRun) -> dict:
    s, run = mr.summary, mr.run
    return {
        "iae": s["iae"],
        "settle": settling_time(run),
        "limited_time": s["limited_time"],
        "max_direction_error_deg": s["max_direction_error_deg"],
        "max_force": float(np.nanmax(np.abs(run.u_cmd), initial=0.0)),
        "min_alpha": s["min_alpha"],
    }


def first_demand(run: RunData, allocator) -> dict | None:
    """At the last set-point change: ``tau_uc``, its angle to the nearest worst-gain direction, direct's gain along it.

    A zero ``tau_uc`` has no direction: its angle and gain are None.
    """
    changes = np.flatnonzero(np.any(np.diff(run.eta_ref, axis=0) != 0, axis=1)) + 1
    if not len(changes):
        return None
    k = int(changes[-1])
    tau = run.tau_uc[k]
    cfg = allocator.configuration_for(healthy=tuple(bool(h) for h in run.healthy[k]))
    a = np.asarray(allocator.authority)
    corners = cfg.ams.corners()
    gains = np.array([cfg.pinv_box.gauge(c) for c in corners])
    worst = corners[gains >= gains.max() - 1e-9] / a
    x = tau / a
    out = {"t": float(k * run.dt), "tau_uc": tau.tolist(), "normalised": x.tolist(), "worst_gain": float(gains.max())}
    if not np.any(x):
        return {**out, "angle_deg": None, "gain": None}
    cos = worst @ x / (np.linalg.norm(worst, axis=1) * np.linalg.norm(x))
    gain = cfg.pinv_box.gauge(tau) / cfg.ams.slabs.gauge(tau)
    return {**out, "angle_deg": float(np.degrees(np.arccos(np.clip(cos.max(), -1.0, 1.0)))), "gain": float(gain)}


# ---------------------------------------------------------------- running


def variant_file(source: Path, method: str, name: str, directory: Path) -> Path:
    """A copy of ``source`` with ``allocation: method`` and its own name; vehicle and controller paths made absolute."""
    data = yaml.safe_load(Path(source).read_text())
    data["name"] = name
    data["allocation"] = method
    for key in ("vehicle", "controller"):
        if isinstance(data.get(key), str):
            data[key] = str((Path(source).parent / data[key]).resolve())
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{name}.yaml"
    path.write_text(
        f"# {name}: {Path(source).name} with allocation: {method} (written by dp_analysis.methods)\n"
        + yaml.safe_dump(data, sort_keys=False)
    )
    return path


def case_file(case: Case, scenario_dir: Path) -> Path:
    """The case's scenario in ``scenario_dir``; cases 3 and 4 fall back to the installed ones."""
    path = Path(scenario_dir) / case.file
    if not path.is_file() and case.paper_run is None:
        return DEFAULT_SCENARIO_DIR / case.file
    return path


def run_comparison(
    out_dir: Path,
    scenario_dir: Path,
    paper_results: dict,
    timeout: float,
    methods=tuple(METHODS),
    log=print,
    domain_ids=None,
) -> Comparison:
    """Every case through the graph with every method (reusing the paper runs), measured and drawn."""
    from dp_analysis import report
    from dp_analysis.analysis import open_bag
    from dp_analysis.graph_runs import run_graph
    from dp_analysis.plots import plot_allocation_sets, plot_method_alpha
    from dp_core.config import load_scenario, with_method
    from dp_core.errors import ConfigError
    from dp_core.simulation import simulate
    from dp_graph.domain import fresh_domain_id

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cases = {c.key: c for c in CASES}
    scenarios = {c.key: load_scenario(case_file(c, scenario_dir)) for c in CASES}
    comp = Comparison(out_dir, cases, scenarios)
    for key, case in cases.items():
        source = case_file(case, scenario_dir)
        base = scenarios[key]
        for method in methods:
            name = f"{base.name}-{method}"
            mr = MethodRun(key, method, out_dir / name)
            comp.runs[(key, method)] = mr
            try:
                variant = with_method(base.vehicle, method)
            except ConfigError as exc:
                mr.error = f"{method} refuses this vehicle: {exc.reason}"
                continue
            paper = paper_results.get(case.paper_run) if case.paper_run else None
            if paper is not None and paper.ok and base.vehicle.method == method:
                mr.run, mr.summary, mr.reused = paper.run, paper.summary, paper.name
                mr.out_dir, mr.reference_diff = paper.out_dir, paper.reference_diff
                continue
            path = variant_file(source, method, name, out_dir / "scenarios")
            log(f"methods: {name}")
            code, output, wall = run_graph(
                path, mr.out_dir, next(domain_ids) if domain_ids else fresh_domain_id(), timeout
            )
            mr.wall_time = wall
            mr.out_dir.mkdir(parents=True, exist_ok=True)
            (mr.out_dir / "dp-run.log").write_text(output)
            if code != 0:
                mr.error = f"dp-run exited with code {code} ({mr.out_dir / 'dp-run.log'})"
                continue
            try:
                mr.summary = json.loads((mr.out_dir / "summary.json").read_text())
                recording = open_bag(mr.out_dir / "bag")
                if recording.missing:
                    raise ValueError(f"bag lacks {', '.join(recording.missing)}")
                mr.run = recording.run
            except (OSError, ValueError) as exc:
                mr.error = f"cannot analyse the run: {exc}"
                continue
            import dataclasses

            reference = simulate(dataclasses.replace(base, vehicle=variant, name=name))
            mr.reference_diff = report.compare(mr.run, reference)
            if mr.summary.get("allocation") not in (None, method):
                mr.error = f"the run used {mr.summary.get('allocation')}, not {method}"

    # The sets: nominal and with the failure of experiment 3, from case 1's vehicle.
    vehicle = scenarios["exp1"].vehicle
    allocator = vehicle.allocator(method="direct")
    names = vehicle.thrusters.names
    masks = {"nominal": tuple(True for _ in names)}
    if FAILURE in names:
        masks[f"{FAILURE} failed"] = tuple(n != FAILURE for n in names)
    configs = {label: allocator.configuration_for(healthy=healthy) for label, healthy in masks.items()}
    # N = 0 and X = 0 as asked, and the yaw level of the nominal worst-direction vertex, where the sets differ.
    comp.slices = ((2, 0.0), (0, 0.0), (2, float(worst_corner(configs["nominal"])[2])))
    for label, cfg in configs.items():
        ratio, gain = set_ratios(cfg)
        comp.geometry[label] = {
            "volume_ratio": ratio,
            "worst_gain": gain,
            "square": cfg.square,
            "slice_ratios": [slice_area_ratio(cfg, a, v) for a, v in comp.slices],
        }
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    comp.figures["sets"] = plot_allocation_sets(configs, fig_dir / "allocation_sets.png", comp.slices)
    for key in cases:
        runs = {m: comp.runs[(key, m)].run for m in methods if comp.runs[(key, m)].ok}
        if runs:
            comp.figures[f"alpha_{key}"] = plot_method_alpha(
                runs,
                fig_dir / f"alpha_{key}.png",
                f"{scenarios[key].name}: α (or the scale s of τ_d along τ_uc) and direction error per method",
            )
    if "six" in scenarios:
        six = scenarios["six"].vehicle
        cfg = six.allocator(method="direct").cache.nominal
        ratio, gain = set_ratios(cfg)
        one_way = [t.name for t in six.thrusters.thrusters if t.lower == 0.0 or t.upper == 0.0]
        runs = [comp.runs[("six", m)] for m in methods if comp.runs[("six", m)].ok]
        comp.six = {
            "volume_ratio": ratio,
            "worst_gain": gain,
            "one_way": one_way,
            "duration": scenarios["six"].duration,
            "limited": {mr.method: mr.summary["limited_time"] for mr in runs},
        }
    worst = comp.runs.get(("worst", "scaled"))
    if worst is not None and worst.ok:
        comp.demand = first_demand(worst.run, allocator)
    return comp


# ---------------------------------------------------------------- markdown


def _demand_text(d: dict) -> str:
    """The worst-direction case's reason, from :func:`first_demand`."""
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
            f"| {m} | {fmt_number(x['iae']['n'])} | {fmt_number(x['iae']['e'])} | "
            f"{fmt_number(x['iae']['psi'] * DEG)} | "
            f"{fmt_number(x['settle']) if x['settle'] is not None else 'not settled'} | "
            f"{fmt_number(x['limited_time'])} | "
            f"{fmt_number(x['max_direction_error_deg'])} | {fmt_number(x['max_force'], 5)} | "
            f"{fmt_number(x['min_alpha'])} | "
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
                f"{fmt_number(s['max_direction_error_deg'])}°); time at a limit "
                f"{fmt_number(d['limited_time'])} s against "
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
            lines += [_demand_text(d), ""]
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
