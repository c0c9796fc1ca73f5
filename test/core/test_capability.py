"""Capability: the closed forms against an independent LP, the dynamic level against the static one,
and the batch simulation against single runs."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dp_core import capability as cap
from dp_core.batch import BatchLoop
from dp_core.config import CONFIG_DIR, load_controller, load_scenario, load_vehicle, with_method
from dp_core.errors import ConfigError, InputError
from dp_core.simulation import simulate
from dp_core.vehicle import Current, Wind

from .independent import lp_direct_alpha

ROOT = CONFIG_DIR.parent
SIX = CONFIG_DIR / "vehicle_six.yaml"
WORKBOAT = ROOT / "test" / "data" / "vehicles" / "workboat.yaml"


def _lp_pinv_scale(Bp, L, U, tau_c, w):
    """max t s.t. L <= B† (tau_c + t w) <= U, by HiGHS over (t,) with the box rows as constraints."""
    import highspy

    a, b = Bp @ tau_c, Bp @ w
    if np.any(a > U + 1e-9) or np.any(a < L - 1e-9):
        return 0.0
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = 1, len(b)
    lp.col_cost_ = np.array([-1.0])
    lp.col_lower_, lp.col_upper_ = np.array([0.0]), np.array([1e12])
    lp.row_lower_, lp.row_upper_ = L - a, U - a
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = [0, len(b)]
    lp.a_matrix_.index_ = list(range(len(b)))
    lp.a_matrix_.value_ = b.tolist()
    h.passModel(lp)
    h.run()
    return float(h.getSolution().col_value[0])


def _lp_ams_scale(B, L, U, tau_c, w):
    """max t s.t. B u = tau_c + t w, L <= u <= U: with alpha in [0, 1] over the ray tau_c + T w for a large T."""
    if np.allclose(tau_c, 0.0):
        T = 1e4
        alpha, _ = lp_direct_alpha(B, L, U, T * w)
        return alpha * T
    # Shift: u = u0 + v with B u0 = tau_c (an LP feasibility point), then the ray from tau_c.
    alpha0, u0 = lp_direct_alpha(B, L, U, tau_c)
    if alpha0 < 1.0 - 1e-9:
        return 0.0
    T = 1e4
    alpha, _ = lp_direct_alpha(B, L - u0, U - u0, T * w)
    return alpha * T


@pytest.mark.parametrize(
    "vehicle_file,load",
    [(CONFIG_DIR / "vehicle.yaml", "current"), (SIX, "wind"), (WORKBOAT, "wind"), (WORKBOAT, "current")],
)
def test_static_matches_an_lp_over_the_box(vehicle_file, load):
    vehicle = load_vehicle(vehicle_file)
    result = cap.static_capability(vehicle, cap.accepted_methods(vehicle), load, 15.0, 0.5)
    angles = np.radians(result.directions_deg)
    tau_c, w = cap.load_vectors(vehicle, load, angles, 0.5)
    masks = {f: m for f, m, why in cap.health_cases(vehicle) if not why}
    for case in result.cases:
        if case.failed not in masks:
            continue
        cfg = vehicle.allocator(case.method).configuration_for(healthy=masks[case.failed])
        for i in range(len(angles)):
            if cap.METHOD_SET[case.method] == "pinv_box":
                t = _lp_pinv_scale(cfg.B_pinv, cfg.L, cfg.U, tau_c[i], w[i])
            else:
                t = _lp_ams_scale(cfg.B, cfg.L, cfg.U, tau_c[i], w[i])
            expect = t if load == "current" else math.sqrt(max(t, 0.0))
            assert case.speed[i] == pytest.approx(expect, rel=1e-6, abs=1e-6), (
                case.method,
                case.failed,
                result.directions_deg[i],
            )


def test_paper_vehicle_scaled_equals_direct_under_current():
    """No yaw moment under pure current: the two sets give the same capability."""
    vehicle = load_vehicle()
    result = cap.static_capability(vehicle, ["scaled", "direct"], "current", 5.0)
    by = {(c.method, c.failed): c.speed for c in result.cases}
    for failed in [None, *vehicle.thrusters.names]:
        np.testing.assert_allclose(by[("scaled", failed)], by[("direct", failed)], rtol=1e-4)
    assert by[("scaled", None)][0] == pytest.approx(424.26 / 95.24, rel=1e-3)  # 4 x 150 N / sqrt 2 against d_u


def test_wind_needs_wind_data_and_refused_methods_are_errors():
    with pytest.raises(InputError, match="wind"):
        cap.static_capability(load_vehicle(), ["scaled"], "wind")
    with pytest.raises(ConfigError, match="scaled"):
        cap.static_capability(load_vehicle(SIX), ["scaled"], "wind")
    with pytest.raises(ConfigError, match="unknown allocation method"):
        cap.static_capability(load_vehicle(), ["bogus"], "current")
    with pytest.raises(InputError, match="divide 360"):
        cap.directions(7.0)


def test_dynamic_is_at_most_static_plus_one_percent():
    vehicle = load_vehicle()
    gains = load_controller(vehicle=vehicle).gains
    # 6 halvings of [0, 1.5 x static] leave the held speed within 2.4 % of the static speed below the
    # limit: a dynamic limit 3.5 % or more above the static one still fails the test. 60 deg steps and
    # two RK4 steps per control step (h = 25 ms against the vehicle's time constants of seconds: the
    # substeps refine the integration, not the claim) keep the suite's time down.
    settings = cap.DynamicSettings(duration=120.0, iterations=6, sim_substeps=2)
    static = cap.static_capability(vehicle, ["scaled", "direct"], "current", 60.0)
    jobs, assemble = cap.dynamic_jobs(vehicle, gains, ["scaled", "direct"], "current", 60.0, 0.5, settings, static)
    dynamic = assemble([cap.run_dynamic_job(j) for j in jobs])
    for d, s in zip(dynamic.cases, static.cases):
        assert (d.method, d.failed) == (s.method, s.failed)
        assert np.all(d.speed <= s.speed * 1.01), (d.method, d.failed, d.speed / s.speed)
        assert np.all(d.speed >= 0.5 * s.speed)  # and not trivially small: the loop holds most of it


# ---------------------------------------------------------------- batch = single runs


def _scenarios(method, seed, wind=False):
    base = load_scenario(CONFIG_DIR / "scenarios" / "paper-3-fault-aw.yaml")
    vehicle = base.vehicle
    if wind:
        vehicle = load_vehicle(SIX if method != "scaled" else WORKBOAT)
        base = dataclasses.replace(
            base, vehicle=vehicle, controller=load_controller(CONFIG_DIR / "controller_auto.yaml", vehicle), faults=()
        )
    rng = np.random.default_rng(seed)
    out = []
    for i in range(3):
        sp = tuple(float(v) for v in rng.uniform(-5, 5, 2)) + (float(rng.uniform(-3, 3)),)
        setpoints = (base.setpoints[0], dataclasses.replace(base.setpoints[1], eta=sp))
        sc = dataclasses.replace(
            base,
            name=f"r{i}",
            duration=25.0,
            setpoints=setpoints,
            current=Current(float(rng.uniform(0, 0.8)), float(rng.uniform(-3, 3))),
            wind=Wind(float(rng.uniform(0, 12)), float(rng.uniform(-3, 3))) if wind else None,
            initial=tuple(float(v) for v in rng.uniform(-1, 1, 3)),
            vehicle=with_method(vehicle, method),
        )
        out.append(sc)
    return out


@pytest.mark.parametrize("wind", [False, True])
@pytest.mark.parametrize("method", ["scaled", "clipped", "qp", "direct"])
def test_batch_equals_single_runs(method, wind):
    scenarios = _scenarios(method, seed=hash((method, wind)) % 1000, wind=wind)
    batch = BatchLoop.from_scenarios(scenarios)
    traj = [batch.x.T.copy()]
    for _ in range(scenarios[0].steps):
        batch.step()
        traj.append(batch.x.T.copy())
    traj = np.array(traj)  # (N + 1, K, 6)
    for i, sc in enumerate(scenarios):
        run = simulate(sc)
        single = np.concatenate([run.eta, run.nu], axis=1)
        np.testing.assert_allclose(traj[:, i], single, rtol=0, atol=1e-9)


@pytest.mark.parametrize("method", ["scaled", "clipped", "qp", "direct"])
def test_batch_reports_the_single_runs_alpha(method):
    """Per step and row, the batch's alpha is the single run's: for clipped and qp the scale of tau_d along tau_uc."""
    scenarios = _scenarios(method, seed=11)
    batch = BatchLoop.from_scenarios(scenarios)
    alpha = []
    for _ in range(scenarios[0].steps):
        batch.step()
        alpha.append(batch.alpha.copy())
    alpha = np.array(alpha)  # (N, K)
    for i, sc in enumerate(scenarios):
        run = simulate(sc)
        assert np.any(run.alpha < 0.99), "the scenario should saturate the thrusters"
        np.testing.assert_allclose(alpha[:, i], run.alpha, rtol=0, atol=1e-9)


def test_batch_refuses_what_it_does_not_model():
    sc = load_scenario(CONFIG_DIR / "scenarios" / "paper-1-nominal-aw.yaml")
    with pytest.raises(InputError, match="fault_detection"):
        BatchLoop.from_scenarios([dataclasses.replace(sc, fault_detection=True)])
