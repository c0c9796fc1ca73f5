"""The ``capability`` section of bench/run_bench.py: batch simulation, static and dynamic capability, identification.

* ``batch_sim_steps_per_s``: scenario-steps per second of :class:`dp_core.batch.BatchLoop`
  for K = 1000 paper-vehicle scenarios in random currents (20 Hz, 10 RK4 substeps, scaled);
* ``capability_static_s``: :func:`dp_core.capability.static_capability`, 10 deg x 5 health
  masks x 4 methods on the paper vehicle;
* ``capability_dynamic_s``: ``dp-capability --level dynamic --methods scaled,direct`` on the
  paper vehicle (10 deg, 5 masks, 120 s held, local processes), wall time;
* ``identify_error_pct``: the largest |error| of T_v and K_v (%) over surge, sway and yaw of
  dp_core.identification on the dp-identify manoeuvre run in the reference simulation, noise
  free and with the --nav-noise measurement noise (seed 1), on the paper vehicle.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]


def batch_rate(K: int = 1000, steps: int = 200, repeats: int = 3) -> float:
    from dp_core.batch import BatchLoop
    from dp_core.config import load_controller, load_vehicle

    vehicle = load_vehicle()
    gains = load_controller(vehicle=vehicle).gains
    rng = np.random.default_rng(7)
    ang, sp = rng.uniform(0, 2 * np.pi, K), rng.uniform(0, 1.5, K)
    rates = []
    for _ in range(repeats):
        loop = BatchLoop(
            vehicle,
            gains,
            20.0,
            10,
            current_ned=np.c_[sp * np.cos(ang), sp * np.sin(ang)],
            eta0=np.c_[rng.uniform(-2, 2, (K, 2)), rng.uniform(-1, 1, K)],
        )
        loop.step()
        t0 = time.perf_counter()
        loop.run(steps)
        rates.append(K * steps / (time.perf_counter() - t0))
    return float(np.median(rates))


def static_seconds(repeats: int = 5) -> float:
    from dp_core import capability as cap
    from dp_core.config import load_vehicle

    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        vehicle = load_vehicle()  # the allocator's configurations are part of the cost
        cap.static_capability(vehicle, ["scaled", "clipped", "qp", "direct"], "current", 10.0)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def dynamic_seconds() -> tuple[float, int]:
    t0 = time.monotonic()
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "dp_analysis.capability",
            "--level",
            "dynamic",
            "--methods",
            "scaled,direct",
            "--step-deg",
            "10",
            "--json",
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=3600,
    )
    return time.monotonic() - t0, res.returncode


def identify_errors() -> dict:
    from dp_analysis.identify import NAV_NOISE, identification_scenario
    from dp_core.config import CONFIG_DIR, load_scenario, load_vehicle
    from dp_core.identification import identify
    from dp_core.measurement import MeasurementNoise
    from dp_core.simulation import simulate

    vehicle_file = CONFIG_DIR / "vehicle.yaml"
    vehicle = load_vehicle(vehicle_file)
    data, _ = identification_scenario(vehicle_file, vehicle, "identify")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "identify.yaml"
        path.write_text(yaml.safe_dump(data))
        run = simulate(load_scenario(path))
    tau = run.u_applied @ vehicle.thrusters.B.T
    out = {}
    for label, seed in (("noise_free", None), ("noisy", 1)):
        eta, nu = run.eta, run.nu
        if seed is not None:
            noise = MeasurementNoise(
                position_std=NAV_NOISE["position_std"],
                heading_std=np.radians(NAV_NOISE["heading_std_deg"]),
                velocity_std=NAV_NOISE["velocity_std"],
                yaw_rate_std=np.radians(NAV_NOISE["yaw_rate_std_deg_s"]),
                seed=seed,
            )
            measured = [noise.apply(e, v) for e, v in zip(eta, nu)]
            eta, nu = np.array([m[0] for m in measured]), np.array([m[1] for m in measured])
        ident = identify(nu, tau, run.dt, eta[:, 2])
        err = max(
            np.max(np.abs(np.asarray(ident.T_v) / vehicle.model.T_v - 1)),
            np.max(np.abs(np.asarray(ident.K_v) / vehicle.model.K_v - 1)),
        )
        out[label] = 100.0 * float(err)
    return out


def run(res: dict, quick: bool) -> None:
    res["batch_sim_steps_per_s"] = batch_rate(steps=50 if quick else 200)
    res["batch_sim_K"] = 1000
    res["capability_static_s"] = static_seconds()
    if not quick:
        res["capability_dynamic_s"], res["capability_dynamic_exit"] = dynamic_seconds()
    errors = identify_errors()
    res["identify_error_pct"] = errors
    res["identify_error_pct_noise_free"] = errors["noise_free"]
    res["identify_error_pct_noisy"] = errors["noisy"]


if __name__ == "__main__":
    r: dict = {}
    run(r, "--quick" in sys.argv)
    print(r)
