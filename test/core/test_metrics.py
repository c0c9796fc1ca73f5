"""Run metrics on a hand-built RunData with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dp_core.metrics import final_error, iae, max_overshoot, summary, tracking_error
from dp_core.rundata import RunData

DT = 0.5


def make_run(eta_ref, eta, alpha, u_cmd, L=(-10.0, -5.0), U=(10.0, 5.0), dt=DT) -> RunData:
    eta_ref = np.array(eta_ref, dtype=float)
    eta = np.array(eta, dtype=float)
    N = len(eta_ref)
    assert eta.shape == (N + 1, 3)
    u_cmd = np.array(u_cmd, dtype=float)
    return RunData(
        scenario="synthetic",
        dt=dt,
        names=("a", "b"),
        L=np.array(L),
        U=np.array(U),
        t=np.arange(N + 1) * dt,
        eta=eta,
        nu=np.zeros((N + 1, 3)),
        eta_ref=eta_ref,
        nu_ref=np.zeros((N, 3)),
        tau_uc=np.zeros((N, 3)),
        tau_d=np.zeros((N, 3)),
        alpha=np.array(alpha, dtype=float),
        u_cmd=u_cmd,
        u_applied=np.clip(u_cmd, L, U),
        healthy=np.ones((N, 2), dtype=bool),
    )


@pytest.fixture
def run() -> RunData:
    # A step at k = 1 from (0, 0, 0) to (2, -1, 0.5).
    ref_step = (2.0, -1.0, 0.5)
    return make_run(
        eta_ref=[(0.0, 0.0, 0.0), ref_step, ref_step, ref_step],
        eta=[
            (0.0, 0.0, 0.0),
            (1.0, 0.0, 0.2),
            (2.5, -1.2, 0.6),  # past the set-point in every DOF
            (2.1, -0.9, 0.5),
            (2.3, -1.0, 0.45),  # final state t_N: excluded from IAE, used for the final error
        ],
        alpha=[1.0, 0.5, 0.8, 1.0],
        u_cmd=[
            (0.0, 0.0),
            (10.0, 5.0 + 1e-10),  # within the 1e-9 tolerance: not a violation
            (10.1, -6.0),  # two violations
            (-10.0 - 2e-9, 0.0),  # one violation
        ],
    )


def test_iae_is_left_riemann_sum(run):
    # |e_k| for k = 0..3: n 0, 1, 0.5, 0.1; e 0, 1, 0.2, 0.1; psi 0, 0.3, 0.1, 0
    np.testing.assert_allclose(iae(run), [0.8, 0.65, 0.2], rtol=1e-12)


def test_final_error_at_t_N(run):
    np.testing.assert_allclose(final_error(run), [0.3, 0.0, 0.05], atol=1e-12)


def test_overshoot_past_the_step(run):
    np.testing.assert_allclose(max_overshoot(run), [0.5, 0.2, 0.1], atol=1e-12)


def test_summary_fields(run):
    s = summary(run)
    assert s["scenario"] == "synthetic"
    assert s["steps"] == 4
    assert s["sim_time"] == pytest.approx(2.0)
    assert s["iae"] == pytest.approx({"n": 0.8, "e": 0.65, "psi": 0.2}, rel=1e-12)
    assert s["final_error"] == pytest.approx({"n": 0.3, "e": 0.0, "psi": 0.05}, abs=1e-12)
    assert s["max_overshoot"] == pytest.approx({"n": 0.5, "e": 0.2, "psi": 0.1}, abs=1e-12)
    assert s["max_abs_thrust"] == pytest.approx({"a": 10.1, "b": 6.0})
    assert s["thrust_limit_violations"] == 3
    assert s["min_alpha"] == 0.5
    assert s["saturated_fraction"] == 0.5


def test_no_overshoot_without_a_step():
    r = make_run(
        [(1.0, 1.0, 0.0)] * 3,
        [(0.0, 0.0, 0.0), (2.0, 2.0, 1.0), (1.0, 1.0, 0.0), (1.0, 1.0, 0.0)],
        [1.0] * 3,
        [(0.0, 0.0)] * 3,
    )
    np.testing.assert_array_equal(max_overshoot(r), [0.0, 0.0, 0.0])
    np.testing.assert_allclose(iae(r), [0.5 * (1 + 1 + 0), 0.5 * (1 + 1 + 0), 0.5 * (0 + 1 + 0)])
    s = summary(r)
    assert s["thrust_limit_violations"] == 0 and s["min_alpha"] == 1.0 and s["saturated_fraction"] == 0.0


def test_approach_from_below_is_not_overshoot():
    ref = [(0.0, 0.0, 0.0)] + [(1.0, 0.0, 0.0)] * 3
    eta = [(0.0, 0.0, 0.0), (0.3, 0.0, 0.0), (0.6, 0.0, 0.0), (0.9, 0.0, 0.0), (0.99, 0.0, 0.0)]
    r = make_run(ref, eta, [1.0] * 4, [(0.0, 0.0)] * 4)
    np.testing.assert_array_equal(max_overshoot(r), [0.0, 0.0, 0.0])
    np.testing.assert_allclose(final_error(r), [0.01, 0.0, 0.0], atol=1e-12)


def test_yaw_error_wraps_across_180_degrees():
    d = math.radians
    ref = [(0.0, 0.0, d(170.0))] + [(0.0, 0.0, d(-170.0))] * 2  # a +20 deg step across 180
    eta = [(0.0, 0.0, d(170.0)), (0.0, 0.0, d(178.0)), (0.0, 0.0, d(-165.0)), (0.0, 0.0, d(-171.0))]
    r = make_run(ref, eta, [1.0] * 3, [(0.0, 0.0)] * 3)
    # errors: 0, 12 deg, -5 deg (k = 0..2); final 1 deg
    np.testing.assert_allclose(iae(r)[2], DT * d(17.0), rtol=1e-12)
    np.testing.assert_allclose(final_error(r)[2], d(1.0), rtol=1e-9)
    np.testing.assert_allclose(max_overshoot(r)[2], d(5.0), rtol=1e-9)


@pytest.mark.parametrize(
    "ref_deg, psi_deg, want_deg",
    [(179.0, -179.0, -2.0), (-179.0, 179.0, 2.0), (180.0, 0.0, 180.0), (0.0, 180.0, 180.0)],
)
def test_tracking_error_wraps_yaw(ref_deg, psi_deg, want_deg):
    e = tracking_error(np.array([1.0, 2.0, math.radians(ref_deg)]), np.array([0.5, 3.0, math.radians(psi_deg)]))
    np.testing.assert_allclose(e, [0.5, -1.0, math.radians(want_deg)], atol=1e-12)
