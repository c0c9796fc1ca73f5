"""``report.md`` of the paper's four experiments: table, figures, and a verdict per claim of §4.

Every verdict is computed from the recorded runs with the criteria stated
below (and printed in the report); none is written in by hand:

- *settled*: final error ``|n|, |e| <= POS_TOL`` and ``|psi| <= HEADING_TOL_DEG``.
- *good performance* (claims 1, 3): no commanded thruster force outside
  ``[L, U]`` (the demands are feasible), settled at the end, and the overshoot
  in every stepped DOF at most ``OVERSHOOT_FRAC`` of that DOF's step.
- *severe degradation* (claim 2): IAE of the run over IAE of run 1 above
  ``SEVERE_IAE_RATIO`` in at least one DOF, or an overshoot above
  ``SEVERE_OVERSHOOT_FRAC`` of the step; the paper ties it to infeasible
  demands, so limit violations > 0 are required too.
- *slightly different* (claim 3): IAE of run 3 over run 1 within
  ``[1 / SLIGHT_IAE_RATIO, SLIGHT_IAE_RATIO]`` in every DOF.
- *unstable* (claim 4): a non-finite state, or not settled at the end *and*
  an error envelope that does not decay: with ``E(t) = max_i |e_i(t)| / step_i``
  after the last set-point change, ``max E`` over the last third of that
  interval is at least ``DECAY_RATIO`` times ``max E`` over the middle third
  (above ``GROWTH_RATIO``: growing). The graph run is judged on its own
  horizon, and the in-process reference simulation (``dp_core.simulation``,
  no ROS) of the same scenario is judged over ``EXTENDED_FACTOR`` times it;
  claim 4 agrees only if both are unstable.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dp_core.metrics import AXES, tracking_error
from dp_core.rundata import RunData

POS_TOL = 0.1  # m, n and e
HEADING_TOL_DEG = 1.0  # deg
OVERSHOOT_FRAC = 0.10
SEVERE_IAE_RATIO = 2.0
SEVERE_OVERSHOOT_FRAC = 0.25
SLIGHT_IAE_RATIO = 1.5
DECAY_RATIO = 0.9
GROWTH_RATIO = 1.1
EXTENDED_FACTOR = 3.0
#: Reference-simulation sensitivity of experiment 4: step scales (n, e; psi kept) and currents (m/s).
SENSITIVITY_STEP_SCALES = (1.0, 2.0, 3.0)
SENSITIVITY_CURRENTS = (0.0, None)  # None: the scenario's own current

DEG = 180.0 / math.pi
TITLES = {
    1: "nominal, anti-windup on",
    2: "nominal, anti-windup off",
    3: "stern-port failed and accommodated, anti-windup on",
    4: "stern-port failed and accommodated, anti-windup off",
}
FIGURE_CAPTIONS = {
    "positions": "positions (cf. Figs. 7, 9, 11, 13)",
    "velocities": "velocities (cf. Figs. 7, 9, 11, 13)",
    "forces": "generalised forces (cf. Figs. 7, 9, 11, 13)",
    "thrusters": "thruster forces (cf. Figs. 8, 10, 12, 14)",
    "alpha": "scaling factor α and events",
}


# ---------------------------------------------------------------- measurements


@dataclass
class RunResult:
    """One experiment: its scenario, where it went, and what the graph recorded (or why it failed)."""

    number: int
    name: str
    scenario_file: Path
    out_dir: Path
    summary: dict | None = None  # summary.json written by dp-run
    run: RunData | None = None  # load_run of its bag
    figures: dict[str, Path] = field(default_factory=dict)
    error: str | None = None
    wall_time: float | None = None  # s, the dp-run process, start to exit
    reference: dict | None = None  # summary() of the in-process reference simulation
    reference_diff: dict | None = None  # compare() of the graph run against it

    @property
    def ok(self) -> bool:
        return self.error is None and self.summary is not None and self.run is not None


def setpoint_changes(run: RunData) -> np.ndarray:
    """The steps ``k >= 1`` at which the set-point changes."""
    return np.flatnonzero(np.any(np.diff(run.eta_ref, axis=0) != 0, axis=1)) + 1


def steps_of(run: RunData) -> np.ndarray:
    """Per DOF, the largest set-point change in the run (n, e in m; psi in rad)."""
    k = setpoint_changes(run)
    if not len(k):
        return np.zeros(3)
    return np.abs(tracking_error(run.eta_ref[k], run.eta_ref[k - 1])).max(axis=0)


def is_settled(final_error: dict) -> bool:
    return final_error["n"] <= POS_TOL and final_error["e"] <= POS_TOL and final_error["psi"] * DEG <= HEADING_TOL_DEG


def overshoot_fraction(summary_: dict, steps: np.ndarray) -> float:
    fracs = [summary_["max_overshoot"][a] / s for a, s in zip(AXES, steps) if s > 1e-12]
    return max(fracs, default=0.0)


def iae_ratios(a: dict, b: dict) -> dict[str, float]:
    """IAE of ``a`` over IAE of ``b`` per DOF."""
    return {ax: (a["iae"][ax] / b["iae"][ax]) if b["iae"][ax] > 0 else math.inf for ax in AXES}


@dataclass
class Stability:
    kind: str  # settled | decaying | sustained | growing | diverged
    middle: float  # max normalised error over the middle third after the last step
    last: float  # ... over the last third
    ratio: float  # last / middle
    per_dof: dict  # last / middle per DOF
    final_error: dict
    settle_time: float | None  # s, last time the error was outside the tolerance (None: never inside at the end)
    horizon: float  # s

    @property
    def unstable(self) -> bool:
        return self.kind in ("sustained", "growing", "diverged")

    def describe(self) -> str:
        fe = self.final_error
        text = (
            f"final error n {fe['n']:.3g} m, e {fe['e']:.3g} m, ψ {fe['psi'] * DEG:.3g}°; "
            f"error envelope last/middle third {self.ratio:.2f} "
            f"(n {self.per_dof['n']:.2f}, e {self.per_dof['e']:.2f}, ψ {self.per_dof['psi']:.2f})"
        )
        if self.kind == "settled" and self.settle_time is not None:
            text += f"; within tolerance from t = {self.settle_time:.1f} s on"
        return text


def stability(run: RunData) -> Stability:
    """Classify the end of a run: settled, decaying, sustained, growing or diverged (criteria above)."""
    horizon = run.steps * run.dt
    if not (np.isfinite(run.eta).all() and np.isfinite(run.nu).all()):
        nan = dict.fromkeys(AXES, math.nan)
        return Stability("diverged", math.nan, math.nan, math.nan, nan, nan, None, horizon)
    err = np.abs(tracking_error(run.eta_ref, run.eta[:-1]))
    final = dict(zip(AXES, np.abs(tracking_error(run.eta_ref[-1], run.eta[-1])).tolist()))
    changes = setpoint_changes(run)
    k0 = int(changes[-1]) if len(changes) else 0
    steps = steps_of(run)
    scale = np.where(steps > 1e-12, steps, np.array([1.0, 1.0, 1.0]))  # no step: m and rad
    tail = err[k0:]
    m = len(tail)
    thirds = (tail[m // 3 : 2 * m // 3], tail[2 * m // 3 :])
    mid_dof = thirds[0].max(axis=0, initial=0.0)
    last_dof = thirds[1].max(axis=0, initial=0.0)
    middle = float((mid_dof / scale).max())
    last = float((last_dof / scale).max())

    def ratio(a, b):
        return a / b if b > 0 else (1.0 if a == 0 else math.inf)

    per_dof = {ax: ratio(float(last_dof[i]), float(mid_dof[i])) for i, ax in enumerate(AXES)}
    r = ratio(last, middle)
    outside = (err[:, :2] > POS_TOL).any(axis=1) | (err[:, 2] * DEG > HEADING_TOL_DEG)
    idx = np.flatnonzero(outside)
    settled = is_settled(final)
    settle_time = ((idx[-1] + 1) * run.dt if len(idx) else 0.0) if settled else None
    if settled:
        kind = "settled"
    elif r > GROWTH_RATIO:
        kind = "growing"
    elif r >= DECAY_RATIO:
        kind = "sustained"
    else:
        kind = "decaying"
    return Stability(kind, middle, last, r, per_dof, final, settle_time, horizon)


def reference_run(scenario) -> RunData:
    """The in-process reference simulation of ``scenario`` (no ROS)."""
    from dp_core.simulation import simulate

    return simulate(scenario)


def compare(graph: RunData, ref: RunData) -> dict:
    """Where a graph run departs from the reference: first differing step, its relative size, the largest |delta eta|."""
    if graph.steps != ref.steps:
        return {"same_length": False, "first_step": 0, "first_time": 0.0, "first_rel": math.inf, "max_eta": math.inf}
    signals = ("eta_ref", "tau_uc", "tau_d", "alpha", "u_cmd", "eta", "nu")
    first, rel = None, 0.0
    for name in signals:
        a = getattr(graph, name)[: graph.steps].reshape(graph.steps, -1)
        b = getattr(ref, name)[: ref.steps].reshape(ref.steps, -1)
        diff = np.abs(a - b).max(axis=1)
        idx = np.flatnonzero(diff > 0)
        if len(idx) and (first is None or idx[0] < first):
            first = int(idx[0])
            rel = float(diff[first] / max(np.abs(b[first]).max(), 1e-300))
    return {
        "same_length": True,
        "first_step": first,
        "first_time": None if first is None else first * ref.dt,
        "first_rel": rel,
        "max_eta": float(np.abs(tracking_error(graph.eta, ref.eta)).max()),
    }


@dataclass
class Sensitivity:
    current: float
    step: tuple[float, float, float]  # n, e (m), psi (deg)
    stability: Stability


def extended_reference(scenario, factor: float = EXTENDED_FACTOR) -> Stability:
    from dp_core.simulation import simulate

    return stability(simulate(dataclasses.replace(scenario, duration=scenario.duration * factor)))


def sensitivity(scenario, factor: float = EXTENDED_FACTOR, own: Stability | None = None) -> list[Sensitivity]:
    """Experiment 4's end state in the reference simulation for other step sizes and currents.

    ``own``: the extended reference of the scenario itself, reused for its own step and current.
    """
    from dp_core.config import Setpoint
    from dp_core.simulation import simulate
    from dp_core.vehicle import Current

    out = []
    last = scenario.setpoints[-1]
    first = scenario.setpoints[0].eta
    for speed in SENSITIVITY_CURRENTS:
        current = scenario.current if speed is None else Current(speed, scenario.current.direction)
        for scale in SENSITIVITY_STEP_SCALES:
            eta = (
                first[0] + scale * (last.eta[0] - first[0]),
                first[1] + scale * (last.eta[1] - first[1]),
                last.eta[2],
            )
            setpoints = scenario.setpoints[:-1] + (Setpoint(last.t, eta),)
            if own is not None and scale == 1.0 and speed is None:
                out.append(Sensitivity(current.speed, (eta[0], eta[1], eta[2] * DEG), own))
                continue
            variant = dataclasses.replace(
                scenario, duration=scenario.duration * factor, setpoints=setpoints, current=current
            )
            out.append(Sensitivity(current.speed, (eta[0], eta[1], eta[2] * DEG), stability(simulate(variant))))
    return out


# ---------------------------------------------------------------- verdicts


@dataclass
class Verdict:
    claim: int
    paper: str
    outcome: str  # agrees | does not agree | partly agrees | not evaluated
    sentence: str


def _good(res: RunResult) -> tuple[bool, str]:
    s = res.summary
    steps = steps_of(res.run)
    over = overshoot_fraction(s, steps)
    settled = is_settled(s["final_error"])
    n_forces = res.run.u_cmd.size
    fe = s["final_error"]
    good = s["thrust_limit_violations"] == 0 and settled and over <= OVERSHOOT_FRAC
    text = (
        f"{s['thrust_limit_violations']} of {n_forces} commanded thruster forces outside the limits "
        f"(max |u| {max(s['max_abs_thrust'].values()):.1f} N), min α {s['min_alpha']:.3g} "
        f"(α < 1 in {100 * s['saturated_fraction']:.1f} % of the steps), final error n {fe['n']:.2g} m, "
        f"e {fe['e']:.2g} m, ψ {fe['psi'] * DEG:.2g}° ({'settled' if settled else 'not settled'}), "
        f"overshoot {100 * over:.1f} % of the step"
    )
    return good, text


def _ratios_text(r: dict) -> str:
    return ", ".join(f"{ax} {v:.2f}" for ax, v in zip(("n", "e", "ψ"), r.values()))


def verdicts(
    results: dict[int, RunResult], extended: Stability | None, sens: list[Sensitivity] | None = None
) -> list[Verdict]:
    """One verdict per claim of §4, from the runs (``results[1..4]``), the extended reference of run 4
    and (for the wording only) its sensitivity to the step and the current."""
    out = []
    ok = {k: r for k, r in results.items() if r.ok}

    def missing(claim, paper, needed):
        names = ", ".join(results[k].name if k in results else f"run {k}" for k in needed if k not in ok)
        return Verdict(claim, paper, "not evaluated", f"Not evaluated: the run(s) {names} did not complete.")

    paper1 = "demands feasible, forces within the limits, good performance despite saturation"
    if 1 in ok:
        good, text = _good(ok[1])
        out.append(
            Verdict(
                1,
                paper1,
                "agrees" if good else "does not agree",
                f"Run 1 measured {text}; good performance needs 0 violations, a settled end and overshoot "
                f"≤ {100 * OVERSHOOT_FRAC:.0f} % of the step, so it {'agrees' if good else 'does not agree'} "
                f"with the paper.",
            )
        )
    else:
        out.append(missing(1, paper1, [1]))

    paper2 = "severe degradation without anti-windup (infeasible demands, integrator windup)"
    if 1 in ok and 2 in ok:
        s1, s2 = ok[1].summary, ok[2].summary
        ratios = iae_ratios(s2, s1)
        over = overshoot_fraction(s2, steps_of(ok[2].run))
        severe = max(ratios.values()) > SEVERE_IAE_RATIO or over > SEVERE_OVERSHOOT_FRAC
        infeasible = s2["thrust_limit_violations"] > 0
        agree = severe and infeasible
        settled = is_settled(s2["final_error"])
        out.append(
            Verdict(
                2,
                paper2,
                "agrees" if agree else "does not agree",
                f"Run 2 has IAE {_ratios_text(ratios)} times run 1's, an overshoot of {100 * over:.0f} % of "
                f"the step and {s2['thrust_limit_violations']} commanded forces outside the limits "
                f"(max |u| {max(s2['max_abs_thrust'].values()):,.0f} N); severe means an IAE ratio "
                f"> {SEVERE_IAE_RATIO:g} or an overshoot > {100 * SEVERE_OVERSHOOT_FRAC:.0f} %, with "
                f"violations > 0, so it {'agrees' if agree else 'does not agree'} with the paper"
                f"{' (and, as the paper says, the vehicle finally reaches the set-point)' if settled else ''}.",
            )
        )
    else:
        out.append(missing(2, paper2, [1, 2]))

    paper3 = "with one thruster failed still good, only slightly different from experiment 1"
    if 1 in ok and 3 in ok:
        good, text = _good(ok[3])
        ratios = iae_ratios(ok[3].summary, ok[1].summary)
        slight = all(1.0 / SLIGHT_IAE_RATIO <= v <= SLIGHT_IAE_RATIO for v in ratios.values())
        agree = good and slight
        out.append(
            Verdict(
                3,
                paper3,
                "agrees" if agree else "does not agree",
                f"Run 3 measured {text}, and IAE {_ratios_text(ratios)} times run 1's; good as in claim 1 "
                f"and 'slightly different' = every IAE ratio within [{1 / SLIGHT_IAE_RATIO:.2f}, "
                f"{SLIGHT_IAE_RATIO:g}], so it {'agrees' if agree else 'does not agree'} with the paper.",
            )
        )
    else:
        out.append(missing(3, paper3, [1, 3]))

    paper4 = "unstable without anti-windup after the failure"
    if 4 in ok:
        st = stability(ok[4].run)
        s4 = ok[4].summary
        ratio3 = f" IAE {_ratios_text(iae_ratios(s4, ok[3].summary))} times run 3's;" if 3 in ok else ""
        graph = (
            f"Run 4 ({st.horizon:.0f} s through the graph) ends '{st.kind}': {st.describe()};{ratio3} "
            f"{s4['thrust_limit_violations']} commanded forces outside the limits."
        )
        if extended is None:
            outcome = "agrees" if st.unstable else "does not agree"
            tail = ""
        else:
            ext = (
                f" The reference simulation (in-process, not the graph) of the same scenario over "
                f"{extended.horizon:.0f} s ends '{extended.kind}': {extended.describe()}."
            )
            if st.unstable and extended.unstable:
                outcome, tail = "agrees", ext + " Both are unstable by the criterion, so it agrees with the paper."
            elif st.unstable:
                outcome, tail = (
                    "partly agrees",
                    ext
                    + (
                        " Within the run it looks unstable, but over the longer horizon it converges: with this step and "
                        "current the loop is badly degraded, not unstable, which differs from the paper."
                    ),
                )
            elif extended.unstable:
                outcome, tail = (
                    "partly agrees",
                    ext + (" The run itself is not unstable by the criterion, though the longer reference run is."),
                )
            else:
                outcome, tail = (
                    "does not agree",
                    ext
                    + (
                        " Neither is unstable by the criterion (envelope last/middle third < "
                        f"{DECAY_RATIO:g} or settled): with this step and current the reproduction differs from the "
                        "paper — the loop is badly degraded (a large, slowly decaying oscillation) but converges."
                    ),
                )
        if sens:
            unstable = [x for x in sens if x.stability.unstable]
            if unstable and outcome != "agrees":
                tail += (
                    " The reference simulation does not settle (unstable by the same criterion) for "
                    + "; ".join(
                        f"a step to n {x.step[0]:g} m, e {x.step[1]:g} m with a {x.current:g} m/s current "
                        f"('{x.stability.kind}', last/middle {x.stability.ratio:.2f})"
                        for x in unstable
                    )
                    + ": the paper's instability is reproduced for larger steps, so claim 4 depends on the step "
                    "and the current (see the evidence table)."
                )
            elif not unstable:
                tail += " None of the step and current variants of the reference simulation is unstable either."
        out.append(Verdict(4, paper4, outcome, graph + tail))
    else:
        out.append(missing(4, paper4, [4]))
    return out
