"""Experiment 5 of ``report.md``: an unannounced thruster failure, found or not.

The paper's set-point and current, and an unannounced ``stern_port`` failure
5 s into the step (``config/scenarios/exp-5-fdi-*.yaml``), three runs through
the node graph:

- ``none``: no detector: the allocator keeps distributing over a dead thruster;
- ``feedback``: the ``fault_detector`` with thruster feedback;
- ``motion``: the ``fault_detector`` with the feedback absent (motion only).

Measured from each bag, with no number written in by hand:

- *detection time*: first step at which the detector's status says stern_port
  ``confirmed``, minus the fault's step, in s (the accommodation acts
  ``delay_steps`` later);
- *excursion*: the horizontal distance (m) and the heading difference (deg)
  between the run and the same scenario **without the fault**, simulated
  in-process (``dp_core.simulation``, which a lock-step graph run reproduces
  to 1e-9): the position the fault cost;
- *IAE* per DOF against the set-point (as in the paper runs' table), and the
  largest excursion.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dp_core.metrics import summary
from dp_core.rundata import RunData

#: key -> scenario file (in the paper's scenario directory), in report order.
FILES = {
    "none": "exp-5-fdi-none.yaml",
    "feedback": "exp-5-fdi-feedback.yaml",
    "motion": "exp-5-fdi-motion.yaml",
}
LABELS = {"none": "no detection", "feedback": "detection with feedback", "motion": "motion-only detection"}
STATE_CODES = {"ok": 0, "suspect": 1, "confirmed": 2}
DEG = 180.0 / math.pi
#: s shown before and after the fault in the figures.
ZOOM_BEFORE, ZOOM_AFTER = 10.0, 50.0


@dataclass
class DetectionRun:
    """One run of experiment 5 and what was measured from its bag (or why it failed)."""

    key: str
    scenario_file: Path
    out_dir: Path
    scenario: object = None
    run: RunData | None = None
    summary: dict | None = None
    trace: dict | None = None  # detector status per step (None: no detector in the run)
    excursion: np.ndarray | None = None  # (N+1,) m, distance to the fault-free run
    heading_excursion: np.ndarray | None = None  # (N+1,) deg
    figure: Path | None = None
    error: str | None = None
    wall_time: float | None = None
    measures: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        return LABELS[self.key]

    @property
    def ok(self) -> bool:
        return self.error is None and self.run is not None


def missing_files(scenario_dir: Path) -> list[str]:
    return [f for f in FILES.values() if not (Path(scenario_dir) / f).is_file()]


def detector_trace(bag: Path) -> dict | None:
    """The detector's status per step as arrays (state codes, statistic, kind), or None if the run had none."""
    from dp_analysis.analysis import read_messages

    messages, _ = read_messages(bag, {"/dp/fault_detector/status"})
    status = sorted(messages.get("/dp/fault_detector/status", []), key=lambda m: m.step)
    if not status:
        return None
    return {
        "step": np.array([m.step for m in status], dtype=np.int64),
        "state": np.array([[STATE_CODES.get(s, -1) for s in m.state] for m in status], dtype=np.int64),
        "statistic": np.array([list(m.statistic) for m in status], dtype=float),
        "kind": list(status[-1].kind),
        "names": list(status[-1].names),
        "rejected_inputs": int(status[-1].rejected_inputs),
        "refused": int(status[-1].refused),
    }


def fault_free(scenario) -> RunData:
    """The same scenario with no fault, simulated in-process: the path the fault takes the vehicle off."""
    from dp_core.simulation import simulate

    return simulate(dataclasses.replace(scenario, faults=(), fault_detection=False))


def excursions(run: RunData, free: RunData) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal distance (m) and wrapped heading difference (deg) of ``run`` from ``free``, per state."""
    d = np.hypot(run.eta[:, 0] - free.eta[:, 0], run.eta[:, 1] - free.eta[:, 1])
    dpsi = np.abs(np.angle(np.exp(1j * (run.eta[:, 2] - free.eta[:, 2])))) * DEG
    return d, dpsi


def measure(res: DetectionRun, free: RunData) -> dict:
    """Detection time, IAE, the largest excursion and the end state of one run."""
    scenario = res.scenario
    fault = next(f for f in scenario.faults if f.failed)
    index = scenario.vehicle.thrusters.index(fault.thruster)
    k_fault = scenario.step_of(fault.t)
    res.excursion, res.heading_excursion = excursions(res.run, free)
    s = summary(res.run)
    out = {
        "thruster": fault.thruster,
        "fault_t": k_fault / scenario.control_rate,
        "iae": s["iae"],
        "final_error": s["final_error"],
        "max_excursion_m": float(res.excursion.max()),
        "max_heading_excursion_deg": float(res.heading_excursion.max()),
        "t_max_excursion": float(res.run.t[int(np.argmax(res.excursion))]),
        "final_excursion_m": float(res.excursion[-1]),
        "min_alpha_after_fault": float(res.run.alpha[k_fault:].min(initial=1.0)),
        "mean_alpha_after_fault": float(res.run.alpha[k_fault:].mean()) if res.run.steps > k_fault else 1.0,
        "detected": None,
        "detection_s": None,
        "accommodated_t": None,
        "kind": "",
        "blamed": [],
    }
    trace = res.trace
    if trace is not None:
        confirmed = np.flatnonzero(trace["state"][:, index] == STATE_CODES["confirmed"])
        out["detected"] = bool(len(confirmed))
        if len(confirmed):
            k = int(trace["step"][confirmed[0]])
            out["detection_s"] = (k - k_fault) / scenario.control_rate
            out["kind"] = trace["kind"][index]
        out["blamed"] = [
            trace["names"][i]
            for i in range(trace["state"].shape[1])
            if i != index and (trace["state"][:, i] == STATE_CODES["confirmed"]).any()
        ]
        removed = np.flatnonzero(~res.run.healthy[:, index])
        out["accommodated_t"] = float(res.run.t[removed[0]]) if len(removed) else None
    return out


# ---------------------------------------------------------------- figures


def plot(res: DetectionRun, path: Path) -> Path:
    """Excursion, alpha and the detector's states (and statistics) of one run."""
    from dp_analysis import plots

    run = res.run
    m = res.measures
    t = run.t
    fig, axes = plots.new_figure(4)
    ax = axes[0]
    ax.plot(t, res.excursion, label="distance to the fault-free run [m]")
    ax.plot(t, res.heading_excursion / 10.0, label="heading difference [deg / 10]")
    _events(ax, m)
    plots.finish_axes(ax, "excursion")
    ax = axes[1]
    ax.plot(t[: run.steps], run.alpha, label="α")
    ax.set_ylim(-0.05, 1.05)
    _events(ax, m)
    plots.finish_axes(ax, "α")
    if res.trace is None:
        for ax in axes[2:]:
            ax.text(0.5, 0.5, "no fault detector in this run", ha="center", va="center", transform=ax.transAxes)
            ax.set_yticks([])
    else:
        tr = res.trace
        ts = tr["step"] / res.scenario.control_rate
        for i, name in enumerate(tr["names"]):
            axes[2].plot(ts, tr["statistic"][:, i], label=name)
            axes[3].step(ts, tr["state"][:, i] + 0.06 * (i - 1.5), where="post", label=name)
        _events(axes[2], m)
        plots.finish_axes(axes[2], "statistic")
        axes[3].set_yticks([0, 1, 2], ["ok", "suspect", "confirmed"])
        axes[3].set_ylim(-0.4, 2.4)
        _events(axes[3], m)
        plots.finish_axes(axes[3], "state")
    # Around the fault: before it nothing happens, and 50 s after it every run is back on the fault-free path.
    axes[-1].set_xlim(max(0.0, m["fault_t"] - ZOOM_BEFORE), min(float(t[-1]), m["fault_t"] + ZOOM_AFTER))
    axes[-1].set_xlabel("t [s]")
    return plots.save_figure(fig, path, f"experiment 5, {res.label}: {m['thruster']} fails at t = {m['fault_t']:g} s")


def plot_comparison(results: list[DetectionRun], path: Path) -> Path:
    from dp_analysis import plots

    fig, axes = plots.new_figure(2)
    for res in results:
        if res.ok:
            axes[0].plot(res.run.t, res.excursion, label=res.label)
            axes[1].plot(res.run.t, res.heading_excursion, label=res.label)
    plots.finish_axes(axes[0], "distance to the fault-free run [m]")
    plots.finish_axes(axes[1], "heading difference [deg]")
    fault_t = next((r.measures["fault_t"] for r in results if r.ok), None)
    if fault_t is not None:
        axes[-1].set_xlim(max(0.0, fault_t - ZOOM_BEFORE), min(float(results[0].run.t[-1]), fault_t + ZOOM_AFTER))
    axes[-1].set_xlabel("t [s]")
    return plots.save_figure(fig, path, "experiment 5: what the unannounced failure cost, per run")


def _events(ax, m: dict) -> None:
    ax.axvline(m["fault_t"], color="tab:red", linewidth=0.8)
    if m.get("accommodated_t") is not None:
        ax.axvline(m["accommodated_t"], color="tab:orange", linestyle=":", linewidth=1.0)


# ---------------------------------------------------------------- the section


def analyse(res: DetectionRun) -> None:
    """Read the bag of a finished run and fill the measures and the figure (or the error)."""
    from dp_analysis.analysis import open_bag

    try:
        recording = open_bag(res.out_dir / "bag")
        if recording.missing:
            raise ValueError(f"bag lacks {', '.join(recording.missing)}")
        res.run = recording.run
        res.trace = detector_trace(res.out_dir / "bag")
        if res.scenario.fault_detection and res.trace is None:
            raise ValueError("the run had a detector but its bag holds no /dp/fault_detector/status")
        res.measures = measure(res, fault_free(res.scenario))
        figures = res.out_dir / "figures"
        figures.mkdir(parents=True, exist_ok=True)
        res.figure = plot(res, figures / "detection.png")
    except (OSError, ValueError) as exc:
        res.error = f"cannot analyse the run: {exc}"
        res.run = None


def _s(v, unit: str = "s", digits: int = 2) -> str:
    return "—" if v is None else f"{v:.{digits}f} {unit}"


def _table(results: list[DetectionRun]) -> list[str]:
    lines = [
        "| run | detection time | accommodated from t | kind found | IAE n / e [m s] | IAE ψ [deg s] | "
        "largest excursion [m] (at t) | largest heading difference [deg] | final error n / e [m], ψ [deg] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for res in results:
        if not res.ok:
            lines.append(f"| {res.label} | failed: {res.error} |  |  |  |  |  |  |  |")
            continue
        m = res.measures
        if m["detected"] is None:
            det = "no detector"
        elif not m["detected"]:
            det = "not detected"
        else:
            det = _s(m["detection_s"])
        fe = m["final_error"]
        lines.append(
            f"| {res.label} | {det} | {_s(m['accommodated_t'])} | {m['kind'] or '—'} | "
            f"{m['iae']['n']:.1f} / {m['iae']['e']:.1f} | {m['iae']['psi'] * DEG:.1f} | "
            f"{m['max_excursion_m']:.2f} ({m['t_max_excursion']:.1f} s) | {m['max_heading_excursion_deg']:.1f} | "
            f"{fe['n']:.3f} / {fe['e']:.3f}, {fe['psi'] * DEG:.2f} |"
        )
    return lines


def findings(results: list[DetectionRun]) -> list[str]:
    """Sentences computed from the measures: what detection bought, run by run."""
    by = {r.key: r for r in results if r.ok}
    out = []
    base = by.get("none")
    for key in ("feedback", "motion"):
        res = by.get(key)
        if res is None:
            continue
        m = res.measures
        if not m["detected"]:
            out.append(f"- {res.label}: the failure was **not confirmed** in {res.scenario.duration:g} s.")
            continue
        sentence = (
            f"- {res.label}: {m['thruster']} confirmed **{m['kind']}** {m['detection_s']:.2f} s after it failed, "
            f"accommodated from t = {m['accommodated_t']:.2f} s"
        )
        sentence += (
            "; no healthy thruster was blamed" if not m["blamed"] else f"; **also blamed: {', '.join(m['blamed'])}**"
        )
        if base is not None:
            b = base.measures
            ratio = m["max_excursion_m"] / b["max_excursion_m"] if b["max_excursion_m"] > 0 else math.inf
            iae = sum(m["iae"][a] for a in ("n", "e"))
            iae_b = sum(b["iae"][a] for a in ("n", "e"))
            sentence += (
                f". Its largest excursion from the fault-free path is {m['max_excursion_m']:.2f} m against "
                f"{b['max_excursion_m']:.2f} m without detection ({ratio:.2f}×), its position IAE "
                f"{iae:.1f} against {iae_b:.1f} m s ({iae / iae_b:.2f}×), its largest heading difference "
                f"{m['max_heading_excursion_deg']:.1f}° against {b['max_heading_excursion_deg']:.1f}°"
                if iae_b > 0
                else ""
            )
            worse = [
                what
                for what, a, c in (
                    ("position", m["max_excursion_m"], b["max_excursion_m"]),
                    ("heading", m["max_heading_excursion_deg"], b["max_heading_excursion_deg"]),
                )
                if a > c
            ]
            if worse:
                better = [w for w in ("position", "heading") if w not in worse]
                sentence += f". Detection did **not** reduce the largest {' and '.join(worse)} excursion here" + (
                    f"; it did reduce the {better[0]} one" if better else ""
                )
        out.append(sentence + ".")
    if base is not None:
        b = base.measures
        settled = b["final_excursion_m"] < 0.1 and b["final_error"]["n"] <= 0.1 and b["final_error"]["e"] <= 0.1
        largest = all(b["max_excursion_m"] >= r.measures["max_excursion_m"] for r in by.values())
        text = f"- {base.label}: the allocator went on commanding the dead {b['thruster']} for the whole run; "
        if settled:
            text += (
                f"the integral action of the PI controllers still brought the vehicle onto the fault-free path by "
                f"the end (final excursion {b['final_excursion_m']:.3f} m)"
            )
            text += ", but the way there cost the largest excursion of the three" if largest else ""
        else:
            text += (
                f"it ends {b['final_excursion_m']:.3f} m from the fault-free run, with final errors "
                f"n {b['final_error']['n']:.3f} m, e {b['final_error']['e']:.3f} m"
            )
        out.append(text + ".")
    fb, mo = by.get("feedback"), by.get("motion")
    if fb is not None and mo is not None and fb.measures["detected"] and mo.measures["detected"]:
        gap = mo.measures["detection_s"] - fb.measures["detection_s"]
        out.append(
            "- Without feedback the failure was confirmed "
            + (f"{gap:.2f} s later" if gap > 0 else f"{-gap:.2f} s earlier" if gap < 0 else "as fast")
            + f" ({mo.measures['detection_s']:.2f} s against {fb.measures['detection_s']:.2f} s with feedback); "
            f"the largest excursion differs by {mo.measures['max_excursion_m'] - fb.measures['max_excursion_m']:+.2f} m."
        )
    return out


def render_section(results: list[DetectionRun], out_dir: Path, missing: list[str] | None = None) -> list[str]:
    """The markdown of experiment 5 (its own section, after the paper's)."""
    out_dir = Path(out_dir)
    lines = ["## Experiment 5: an unannounced thruster failure, with and without fault detection", ""]
    if missing:
        return lines + [f"Not run: {', '.join(missing)} not found in the scenario directory.", ""]
    if not results:
        return lines + ["Not run.", ""]
    sc = next((r.scenario for r in results if r.scenario is not None), None)
    if sc is not None:
        fault = next(f for f in sc.faults if f.failed)
        step = sc.setpoints[-1]
        lines += [
            f"The paper runs' set-point (step at t = {step.t:g} s to n {step.eta[0]:g} m, e {step.eta[1]:g} m, "
            f"ψ {math.degrees(step.eta[2]):g}°) and current ({sc.current.speed:g} m/s toward "
            f"{sc.degrees['current.direction_deg']:g}°), anti-windup on, and an **unannounced** {fault.thruster} "
            f"failure at t = {fault.t:g} s: the thruster gives 0 N, nobody tells the fault manager. "
            f"Feedback noise σ = {sc.feedback.noise_std:g} N where feedback is present.",
            "",
        ]
    lines += [
        "*Excursion* is the distance from the same scenario without the fault (in-process reference simulation, "
        "which a lock-step graph run reproduces to 1e-9): the position the fault cost. *Detection time*: fault to "
        "the step whose data the detector confirmed it on (the data of step k include the motion over "
        "[t_k, t_k+1), so 0 s is possible: the fault's own step); the accommodation (the thruster's column "
        "removed from B) acts two steps later. "
        "IAE is against the set-point, as in the paper runs' table.",
        "",
    ]
    lines += _table(results) + [""]
    lines += ["What the numbers show:", ""] + findings(results) + [""]
    ok = [r for r in results if r.ok]
    if ok:
        comparison = plot_comparison(ok, out_dir / "exp-5-excursion.png")
        lines += [
            f"![experiment 5: excursion of the three runs]({Path(os.path.relpath(comparison, out_dir)).as_posix()})",
            "",
        ]
    for res in results:
        if res.figure is not None:
            rel = Path(os.path.relpath(res.figure, out_dir)).as_posix()
            lines += [f"![experiment 5, {res.label}: excursion, α, detector statistics and states]({rel})", ""]
    for res in results:
        rel = Path(os.path.relpath(res.out_dir, out_dir)).as_posix()
        lines.append(f"- {res.label}: `{rel}/summary.json`, bag `{rel}/bag`, log `{rel}/dp-run.log`")
    lines.append("")
    return lines
