"""The in-process reference closed loop (dp_core.simulation) on the paper's scenarios."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dp_core.config import Fault
from dp_core.metrics import final_error, iae, summary
from dp_core.simulation import ClosedLoop, simulate

POS_TOL = 0.05  # m
YAW_TOL = math.radians(0.5)  # rad
LIMIT = 150.0
SP = 2  # index of stern_port


def assert_converged(run):
    err = final_error(run)
    np.testing.assert_allclose(run.eta_ref[-1], (20.0, 20.0, math.pi / 2), atol=1e-12)
    assert err[0] < POS_TOL and err[1] < POS_TOL, err
    assert err[2] < YAW_TOL, err


def test_reference_run_shapes(paper1, paper1_run):
    run = paper1_run
    N = paper1.steps
    assert N == 4000
    assert run.steps == N
    assert run.eta.shape == (N + 1, 3) and run.nu.shape == (N + 1, 3) and run.t.shape == (N + 1,)
    for name in ("eta_ref", "nu_ref", "tau_uc", "tau_d"):
        assert getattr(run, name).shape == (N, 3), name
    assert run.alpha.shape == (N,)
    assert run.u_cmd.shape == run.u_applied.shape == run.healthy.shape == (N, 4)
    assert run.t[0] == 0.0 and run.t[-1] == pytest.approx(200.0)
    np.testing.assert_array_equal(run.eta[0], [0.0, 0.0, 0.0])
    # the set-point changes exactly at step 400 (t = 20 s)
    np.testing.assert_array_equal(run.eta_ref[399], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(run.eta_ref[400], [20.0, 20.0, math.pi / 2])


def test_reference_run_reaches_the_final_setpoint(paper1_run):
    assert_converged(paper1_run)


def test_reference_run_respects_thrust_limits(paper1_run):
    run = paper1_run
    assert np.all(np.abs(run.u_cmd) <= LIMIT + 1e-9), np.abs(run.u_cmd).max()
    assert np.all(np.abs(run.u_applied) <= LIMIT)
    assert summary(run)["thrust_limit_violations"] == 0
    # the actuators really are used up to their limit
    assert np.abs(run.u_cmd).max() == pytest.approx(LIMIT, rel=1e-9)


def test_reference_run_saturates_and_scales(paper1_run):
    run = paper1_run
    assert np.any(run.alpha < 1.0)
    assert np.all((run.alpha > 0.0) & (run.alpha <= 1.0))
    np.testing.assert_allclose(run.tau_d, run.alpha[:, None] * run.tau_uc, rtol=1e-15, atol=0)
    # tau_d = B u: the demanded generalised force is what the thrusters produce
    from dp_core.thrusters import x_configuration

    B = x_configuration().B
    np.testing.assert_allclose(run.u_applied @ B.T, run.tau_d, atol=1e-8)


def test_anti_windup_off_has_larger_iae(paper1, paper1_run):
    no_aw = simulate(dataclasses.replace(paper1, anti_windup=False))
    assert np.all(no_aw.alpha == 1.0)
    assert np.abs(no_aw.u_cmd).max() > LIMIT  # demands beyond the limits ...
    assert np.all(np.abs(no_aw.u_applied) <= LIMIT)  # ... are clipped by the plant
    with_aw, without = iae(paper1_run), iae(no_aw)
    assert without[0] > with_aw[0] and without[1] > with_aw[1], (with_aw, without)


def test_paper3_failed_thruster_is_exactly_zero_and_still_converges(paper3_run):
    run = paper3_run
    assert np.all(run.u_cmd[:, SP] == 0.0)
    assert np.all(run.u_applied[:, SP] == 0.0)
    assert np.all(np.abs(run.u_cmd) <= LIMIT + 1e-9)
    assert np.any(run.alpha < 1.0)
    assert_converged(run)


def test_paper3_healthy_mask_records_the_accommodated_fault(paper3_run):
    """RunData.healthy is "the allocator's mask at step k"; stern_port is out from step 0."""
    run = paper3_run
    assert not run.healthy[:, SP].any(), np.flatnonzero(run.healthy[:, SP])
    assert run.healthy[:, [0, 1, 3]].all()


def test_healthy_mask_matches_the_allocation_of_each_step(paper1):
    """A fault accommodated at t = 30 s: from step 600 on the mask and the commands agree."""
    scenario = dataclasses.replace(paper1, faults=(Fault(30.0, "stern_port", SP, accommodate=True),))
    run = simulate(scenario)
    k = scenario.step_of(30.0)
    assert k == 600
    assert np.any(run.u_cmd[:k, SP] != 0.0)
    assert np.all(run.u_cmd[k:, SP] == 0.0) and np.all(run.u_applied[k:, SP] == 0.0)
    assert run.healthy[:k, SP].all()
    assert not run.healthy[k:, SP].any(), "healthy[k] must be the mask the allocator used at step k"


def test_physical_fault_without_accommodation(paper3):
    scenario = dataclasses.replace(paper3, faults=(Fault(0.0, "stern_port", SP, accommodate=False),))
    run = simulate(scenario)
    assert np.any(run.u_cmd[:, SP] != 0.0)  # the allocator still commands it ...
    assert np.all(run.u_applied[:, SP] == 0.0)  # ... but it gives nothing
    assert run.healthy.all()  # the allocator was never told
    others = [0, 1, 3]
    np.testing.assert_array_equal(run.u_applied[:, others], np.clip(run.u_cmd[:, others], -LIMIT, LIMIT))


def test_runs_are_deterministic(paper1, paper1_run):
    again = simulate(paper1)
    for field in dataclasses.fields(again):
        a, b = getattr(paper1_run, field.name), getattr(again, field.name)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b), field.name
            assert a.tobytes() == b.tobytes(), field.name
        else:
            assert a == b, field.name


def test_closed_loop_step_by_step_matches_simulate(paper1, paper1_run):
    loop = ClosedLoop(paper1)
    for k in range(450):  # through the set-point change at 400
        allocation, u_applied, healthy = loop.step()
        assert healthy == tuple(paper1_run.healthy[k])
        assert allocation.alpha == paper1_run.alpha[k]
        assert allocation.u == tuple(paper1_run.u_cmd[k])
        assert u_applied == tuple(paper1_run.u_applied[k])
        assert loop.plant.x == tuple(np.concatenate([paper1_run.eta[k + 1], paper1_run.nu[k + 1]]))
