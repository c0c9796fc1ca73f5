"""The allocation methods side by side in the same closed loop: a section of the paper report.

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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from dp_core.allocation import METHODS
from dp_core.allocation.ams import set_ratios, slice_area_ratio, worst_corner
from dp_core.config import CONFIG_DIR
from dp_core.metrics import tracking_error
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
