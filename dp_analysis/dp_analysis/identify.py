"""``dp-identify``: the first-order velocity models (22) of a vehicle, from the simulator or from a bag.

::

    dp-identify --vehicle VEHICLE.yaml [--out DIR] [--json] [--nav-noise] [--write-config DIR]
    dp-identify --bag BAG [--json] [--out DIR]

With a vehicle file it runs open-loop force steps on the simulator, one DOF
after the other (:func:`dp_core.identification.design_manoeuvre`), through the
node graph and recorded like any ``dp-run`` (the motion controller in its
open-loop mode), then fits the bag. With a bag it fits any recorded run that
has the applied forces (``/dp/sim/thruster_force``) and odometry: the
navigation output ``/dp/nav/odom`` (what a real vehicle measures) when it was
recorded, else ``/dp/sim/odom``. The fit is :func:`dp_core.identification.identify`.

Exit codes: 0 done; 2 bad input (a vehicle that is not fully actuated, a bag
without the needed topics, an output that exists, data that cannot identify
the model); 3 and 4 as ``dp-run`` (a node died, a time-out). On any failure
nothing is left in ``--out`` or ``--write-config``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from dp_graph.domain import discovery_defaults

discovery_defaults(os.environ)

import numpy as np  # noqa: E402
import yaml  # noqa: E402

from dp_analysis.identify_config import UNITS, IdentifyError, write_config  # noqa: E402
from dp_core.config import CONFIG_DIR, load_scenario, load_vehicle  # noqa: E402
from dp_core.errors import ConfigError  # noqa: E402
from dp_core.identification import Identification, IdentificationError, design_manoeuvre, identify  # noqa: E402
from dp_core.vehicle import DOF  # noqa: E402

#: The navigation noise of ``--nav-noise`` (the navigation node's parameters ``noise.*``):
#: a DVL/INS-class solution at 20 Hz. Seeded, so a run is repeatable.
NAV_NOISE = {
    "position_std": 0.1,  # m, north/east
    "heading_std_deg": 0.5,  # deg
    "velocity_std": 0.02,  # m/s, surge/sway
    "yaw_rate_std_deg_s": 0.2,  # deg/s
    "seed": 1,
}

FORCE_TOPIC = "/dp/sim/thruster_force"
ODOM_TOPICS = ("/dp/nav/odom", "/dp/sim/odom")


# ---------------------------------------------------------------- a bag's signals


@dataclass(frozen=True)
class Signals:
    """Measured ``nu`` at ``k = 0..N`` and applied ``tau = B u`` over each step, from one bag."""

    t: np.ndarray
    nu: np.ndarray
    psi: np.ndarray
    tau: np.ndarray
    dt: float
    odometry_topic: str
    info: dict


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def signals_from_bag(bag: Path) -> Signals:
    """Pair each applied-force message with the odometry before and after the step it acted over.

    Lock-step: the force stamped ``t_k`` acted over ``[t_k, t_k+1)``, between the
    odometry of ``t_k`` and ``t_k+1``. Real time: the simulator stamps the force
    with the end of its step, together with the odometry of that instant. The
    longest run of consecutive steps is used.
    """
    from dp_analysis.analysis import configuration_matrix, custom_data, read_messages
    from dp_analysis.bag import BagError

    bag = Path(bag)
    try:
        messages, _ = read_messages(bag, {FORCE_TOPIC, *ODOM_TOPICS})
        info = custom_data(bag)
    except (BagError, OSError, ValueError) as exc:
        raise IdentifyError(f"{bag}: {exc}") from None
    forces = sorted(messages.get(FORCE_TOPIC, []), key=_stamp)
    topic = next((t for t in ODOM_TOPICS if messages.get(t)), None)
    missing = ([f"{FORCE_TOPIC} (applied thruster forces)"] if not forces else []) + (
        [f"{' or '.join(ODOM_TOPICS)} (odometry)"] if topic is None else []
    )
    if missing:
        raise IdentifyError(f"{bag}: missing topics needed for identification: {', '.join(missing)}")
    names = tuple(forces[0].names)
    B = configuration_matrix(info, names)
    if B is None:
        raise IdentifyError(
            f"{bag}: the bag does not state the thruster configuration matrix B "
            "(custom data 'dp_run' 'B', written by dp-run) for its thrusters"
        )
    rate = float(info.get("control_rate") or 0.0)
    if not rate > 0.0:
        raise IdentifyError(f"{bag}: the bag does not state its control rate (custom data 'dp_run' 'control_rate')")
    dt = 1.0 / rate
    odom = sorted(messages[topic], key=_stamp)
    t_odom = np.array([_stamp(m) for m in odom])
    nu_all = np.array([(m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.angular.z) for m in odom])
    q = [m.pose.pose.orientation for m in odom]
    psi_all = np.array([math.atan2(2.0 * (o.w * o.z + o.x * o.y), 1.0 - 2.0 * (o.y * o.y + o.z * o.z)) for o in q])
    realtime = info.get("mode") == "realtime"
    pairs = []  # (index of the odometry before, force message)
    for f in forces:
        i = int(np.searchsorted(t_odom, _stamp(f) - 1e-6))
        if i < len(t_odom) and abs(t_odom[i] - _stamp(f)) < 1e-6:
            before = i - 1 if realtime else i
            if 0 <= before < len(odom) - 1:
                pairs.append((before, f))
    best, current = [], []
    for pair in pairs:
        if current and pair[0] != current[-1][0] + 1:
            current = []
        current.append(pair)
        if len(current) > len(best):
            best = current
    if len(best) < 20:
        raise IdentifyError(
            f"{bag}: only {len(best)} consecutive steps pair applied forces with odometry; at least 20 are needed"
        )
    first = best[0][0]
    idx = np.arange(first, first + len(best) + 1)
    u = np.array([list(f.force) for _, f in best], dtype=float)
    tau = u @ np.asarray(B, dtype=float).T
    nu = nu_all[idx]
    if not (np.all(np.isfinite(nu)) and np.all(np.isfinite(tau)) and np.all(np.isfinite(psi_all[idx]))):
        raise IdentifyError(f"{bag}: non-finite odometry or forces in the record")
    return Signals(t_odom[idx], nu, psi_all[idx], tau, dt, topic, info)


def fit_signals(signals: Signals) -> Identification:
    try:
        return identify(signals.nu, signals.tau, signals.dt, signals.psi)
    except (IdentificationError, ValueError) as exc:
        raise IdentifyError(str(exc)) from None


# ---------------------------------------------------------------- the manoeuvre on the simulator


def identification_scenario(vehicle_file: Path, vehicle, name: str) -> tuple[dict, object]:
    """The scenario of the identification run: at rest, no current, the force steps in open loop."""
    manoeuvre = design_manoeuvre(vehicle)
    scenario = {
        "name": name,
        "duration": manoeuvre.duration,
        "control_rate": 20.0,
        "sim_substeps": 10,
        "anti_windup": True,
        "current": {"speed": 0.0, "direction_deg": 0.0},
        "initial": {"n": 0.0, "e": 0.0, "psi_deg": 0.0},
        "open_loop": [{"t": s.t, "X": s.tau[0], "Y": s.tau[1], "N": s.tau[2]} for s in manoeuvre.schedule.steps],
        "vehicle": str(Path(vehicle_file).resolve()),
        # Unused in open loop; auto-tuned so that any valid vehicle loads.
        "controller": str(CONFIG_DIR / "controller_auto.yaml"),
    }
    return scenario, manoeuvre


def run_on_simulator(vehicle_file: Path, work: Path, nav_noise: bool, progress: bool) -> Path:
    """Write the scenario into ``work``, run it through the graph into ``work/run``; return the bag."""
    from dp_analysis.graph_runs import GraphUnavailable, require_graph, run_graph

    try:
        require_graph()
    except GraphUnavailable as exc:
        raise IdentifyError(str(exc)) from None
    from dp_graph.domain import fresh_domain_id

    vehicle = load_vehicle(vehicle_file)
    data, manoeuvre = identification_scenario(vehicle_file, vehicle, f"identify-{Path(vehicle_file).stem}")
    scenario_file = work / "identify.yaml"
    scenario_file.write_text(
        "# dp-identify: open-loop force steps per DOF (rest, +F, -F, rest), vehicle at rest, no current.\n"
        f"# amplitudes {', '.join(f'{a:.6g}' for a in manoeuvre.amplitude)} (N, N, N m); "
        f"each level held {', '.join(f'{h:g}' for h in manoeuvre.hold)} s\n" + yaml.safe_dump(data, sort_keys=False)
    )
    try:
        scenario = load_scenario(scenario_file)
    except ConfigError as exc:
        raise IdentifyError(f"the identification scenario does not load: {exc}") from None
    domain_id = int(os.environ["ROS_DOMAIN_ID"]) if os.environ.get("ROS_DOMAIN_ID", "").isdigit() else fresh_domain_id()
    params = None
    if nav_noise:
        params = work / "params.yaml"
        params.write_text(yaml.safe_dump({"navigation": {"noise": dict(NAV_NOISE)}}, sort_keys=False))
    print(
        f"dp-identify: {scenario.name} through the node graph on ROS_DOMAIN_ID={domain_id} "
        f"({scenario.steps} steps{', navigation noise on' if nav_noise else ''})",
        file=sys.stderr,
    )
    # stdout carries only the result: dp-run's output goes to stderr.
    code, _, _ = run_graph(
        scenario_file, work / "run", domain_id, timeout=60.0, params=params, stream=True, progress=progress
    )
    if code != 0:
        raise IdentifyError(f"the identification run failed (dp-run exit code {code}); see the messages above", code)
    return work / "run" / "bag"


# ---------------------------------------------------------------- outputs


def result_dict(ident: Identification, signals: Signals, source: dict, truth=None, kind: str = "first_order") -> dict:
    """The result; ``truth`` ``(T_v, K_v)`` of the simulated vessel of model ``kind``, when known."""
    out = ident.as_dict()
    out["odometry_topic"] = signals.odometry_topic
    out["method"] = "output-error fit of the ZOH-exact first-order model (22), 95 % CIs by the delta method"
    out["source"] = source
    if truth is not None:
        T_true, K_true = (list(map(float, x)) for x in truth)
        out["truth"] = {"T_v": T_true, "K_v": K_true}
        out["error_pct"] = {
            "T_v": [100.0 * (a - b) / b for a, b in zip(ident.T_v, T_true)],
            "K_v": [100.0 * (a - b) / b for a, b in zip(ident.K_v, K_true)],
        }
        if kind != "first_order":
            # A coupled vessel has no per-DOF first-order model: the truth is its diagonal approximation,
            # and what the coupling costs a per-DOF fit is the variance it leaves unexplained.
            out["coupling"] = {
                "model_kind": kind,
                "truth_is": "the per-DOF approximation T_v = M_ii / D_ii, K_v = 1 / D_ii",
                "unexplained": [1.0 - float(f.r2) for f in ident.fits],
            }
    return out


def format_result(result: dict) -> str:
    lines = [f"dp-identify: {result['samples'] - 1} steps of {result['dt']:g} s, odometry {result['odometry_topic']}"]
    head = f"{'DOF':<6} {'T_v [s]':>10} {'95 % CI':>23} {'K_v':>11} {'95 % CI':>25} {'m':>11} {'d':>11} {'R^2':>9}"
    if "error_pct" in result:
        head += f" {'err T_v':>8} {'err K_v':>8}"
    lines.append(head)
    for i, dof in enumerate(DOF):
        ci_T, ci_K = result["ci95"]["T_v"][i], result["ci95"]["K_v"][i]
        line = (
            f"{dof:<6} {result['T_v'][i]:>10.5g} [{ci_T[0]:>10.5g}, {ci_T[1]:>10.5g}] {result['K_v'][i]:>11.5g} "
            f"[{ci_K[0]:>11.5g}, {ci_K[1]:>11.5g}] {result['m'][i]:>11.5g} {result['d'][i]:>11.5g} {result['r2'][i]:>9.6f}"
        )
        if "error_pct" in result:
            line += f" {result['error_pct']['T_v'][i]:>+7.3f}% {result['error_pct']['K_v'][i]:>+7.3f}%"
        lines.append(line)
    lines.append("units: K_v (m/s)/N (surge, sway), (rad/s)/(N m) (yaw); m kg, kg, kg m^2; d N s/m, N s/m, N m s/rad")
    if "coupling" in result:
        left = ", ".join(f"{dof} {u:.3g}" for dof, u in zip(DOF, result["coupling"]["unexplained"]))
        lines.append(
            f"coupled vessel ({result['coupling']['model_kind']}): the errors are against "
            f"{result['coupling']['truth_is']}; the per-DOF fit leaves 1 - R^2 = {left} of the variance unexplained"
        )
    if result.get("current_ned") is not None:
        vn, ve = result["current_ned"]
        lines.append(f"bias: a current constant in NED, fitted as V_n = {vn:.4g} m/s, V_e = {ve:.4g} m/s")
    stability = result.get("stability_on_input_vehicle")
    if stability is not None:
        lines.append(f"the written gains on the input vehicle, checked by {stability['check']}")
        if not stability["ok"]:
            lines.append(f"warning: {stability['message']}")
    return "\n".join(lines)


def residual_figure(ident: Identification, signals: Signals, path: Path) -> None:
    """Per DOF: the measured and the model's velocity, and the residual, against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = signals.t - signals.t[0]
    fig, axes = plt.subplots(3, 2, figsize=(12, 8.5), sharex=True)
    for i, (fit, dof) in enumerate(zip(ident.fits, DOF)):
        unit = UNITS[dof][0]
        ax = axes[i, 0]
        ax.plot(t, signals.nu[:, i], color="0.6", lw=0.8, label="measured")
        ax.plot(t, fit.fitted, color="C0", lw=1.2, label="model (22)")
        ax.set_ylabel(f"{dof} [{unit}]")
        ax.set_title(f"{dof}: T_v = {fit.T_v:.4g} s, K_v = {fit.K_v:.4g}, R² = {fit.r2:.5f}", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
        ax = axes[i, 1]
        ax.plot(t, fit.residuals, color="C3", lw=0.7)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(f"residual [{unit}]")
        ax.set_title(f"{dof}: residual, std {np.std(fit.residuals):.3g} {unit}", fontsize=9)
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def _check_target(path: Path | None, what: str, names=None) -> None:
    if path is None:
        return
    if path.exists() and not path.is_dir():
        raise IdentifyError(f"{what} {path} exists and is not a directory")
    if path.is_dir():
        clash = [p.name for p in path.iterdir()] if names is None else [n for n in names if (path / n).exists()]
        if clash:
            raise IdentifyError(f"{what} {path} already holds {', '.join(sorted(clash)[:5])}; not overwriting it")


def _publish(stage: Path, target: Path) -> None:
    """Move every file of ``stage`` into ``target`` (created), after everything succeeded."""
    target.mkdir(parents=True, exist_ok=True)
    for item in stage.iterdir():
        shutil.move(str(item), str(target / item.name))


# ---------------------------------------------------------------- main


def run(args) -> int:
    out = Path(args.out) if args.out else None
    config_dir = Path(args.write_config) if args.write_config else None
    _check_target(out, "--out")
    _check_target(config_dir, "--write-config", ("vehicle.yaml", "controller.yaml"))
    with contextlib.ExitStack() as stack:
        work = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="dp-identify-")))
        truth, kind = None, "first_order"
        if args.vehicle:
            vehicle_file = Path(args.vehicle)
            try:
                vehicle = load_vehicle(vehicle_file)
            except ConfigError as exc:
                raise IdentifyError(str(exc)) from None
            truth = (vehicle.model.T_v, vehicle.model.K_v)
            kind = vehicle.model.kind
            bag = run_on_simulator(vehicle_file, work, args.nav_noise, not args.no_progress)
            source = {"vehicle": str(vehicle_file.resolve()), "nav_noise": dict(NAV_NOISE) if args.nav_noise else None}
        else:
            bag = Path(args.bag)
            source = {"bag": str(bag.resolve())}
        signals = signals_from_bag(bag)
        ident = fit_signals(signals)
        result = result_dict(ident, signals, source, truth, kind)
        if config_dir is not None:
            stage = work / "config"
            stage.mkdir()
            what = f"{'simulator run of ' + str(Path(args.vehicle).resolve()) if args.vehicle else 'bag ' + str(bag)}"
            result["stability_on_input_vehicle"] = write_config(stage, ident, Path(args.vehicle), what)
            result["written"] = [str(config_dir / "vehicle.yaml"), str(config_dir / "controller.yaml")]
        if out is not None:
            result["out"] = str(out)
            (work / "result").mkdir()
            residual_figure(ident, signals, work / "result" / "residuals.png")
            (work / "result" / "identification.json").write_text(json.dumps(result, indent=2) + "\n")
            if args.vehicle:
                shutil.move(str(work / "identify.yaml"), str(work / "result" / "identify.yaml"))
                shutil.move(str(work / "run"), str(work / "result" / "run"))
        # Everything succeeded: publish.
        if config_dir is not None:
            _publish(work / "config", config_dir)
        if out is not None:
            _publish(work / "result", out)
    if args.json:
        print(json.dumps(result))
    else:
        print(format_result(result))
    stability = result.get("stability_on_input_vehicle")
    if stability and not stability["ok"]:
        print(f"dp-identify: warning: {stability['message']}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="dp-identify",
        description="Identify the first-order velocity models (22) per DOF: on the simulator from a vehicle file, or from a bag.",
    )
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument(
        "--vehicle", help="vehicle YAML: run open-loop force steps on the simulator through the node graph"
    )
    source.add_argument("--bag", help="a recorded run with applied forces and odometry to fit")
    parser.add_argument("--out", help="directory for identification.json, residuals.png (and the run with --vehicle)")
    parser.add_argument("--json", action="store_true", help="print one JSON object (surge, sway, yaw order)")
    parser.add_argument(
        "--nav-noise",
        action="store_true",
        help="with --vehicle: seeded navigation noise on (" + ", ".join(f"{k} {v}" for k, v in NAV_NOISE.items()) + ")",
    )
    parser.add_argument(
        "--write-config", help="with --vehicle: write vehicle.yaml and controller.yaml (rules (22)-(25)) here"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.bag and (args.nav_noise or args.write_config):
        print("dp-identify: --nav-noise and --write-config need --vehicle", file=sys.stderr)
        return 2
    try:
        return run(args)
    except IdentifyError as exc:
        print(f"dp-identify: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("\ndp-identify: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
