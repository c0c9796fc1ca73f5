"""Fault detection and isolation (dp_core.fdi): known answers, properties, bad input, the reference loop."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dp_core.accommodation import Accommodation
from dp_core.config import CONFIG_DIR, Fault, load_scenario, load_vehicle
from dp_core.errors import ConfigError
from dp_core.fdi import FaultDetector
from dp_core.fdi_params import CONFIRMED, OK, DetectorParams
from dp_core.plant import Feedback
from dp_core.simulation import ClosedLoop

VEHICLE = load_vehicle()
DT = 0.05
N = len(VEHICLE.thrusters)


def detector(**params) -> FaultDetector:
    return FaultDetector(VEHICLE.thrusters, VEHICLE.model, DT, DetectorParams(**params), feedback_present=True)


def feed(det, commands, forces):
    """Channel 1 only: (step, detection) pairs."""
    found = []
    for u, f in zip(commands, forces):
        for d in det.step(u, f):
            found.append(d)
    return found


def test_noise_free_step_failure_is_confirmed_at_the_predicted_step():
    det = detector(use_motion=False)
    p = det.params
    u = np.array([40.0, -30.0, 50.0, 20.0])
    k_fault, steps = 100, 200
    commands = [u] * steps
    forces = [u.copy() for _ in range(steps)]
    for f in forces[k_fault:]:
        f[2] = 0.0
    found = feed(det, commands, forces)
    # The first CUSUM sample is |r|/sigma - drift = 25 - 1.5 > threshold: suspect at the fault's step.
    assert 50.0 / p.feedback_std - p.cusum_drift > p.cusum_threshold
    # Confirmed as failed with the fewest samples n >= min_samples whose bounds on e (failed_bound
    # sigma) and F (3 sigma) lie inside failed_efficiency and stuck_min_force.
    n = next(
        n
        for n in range(1, 100)
        if n >= p.min_samples
        and p.failed_bound * p.feedback_std / math.sqrt(n * 50.0**2) <= p.failed_efficiency
        and 3 * p.feedback_std / math.sqrt(n) <= p.stuck_min_force
    )
    assert len(found) == 1
    d = found[0]
    assert (d.index, d.kind, d.onset) == (2, "failed", k_fault)
    assert d.step == k_fault + n - 1
    assert d.effective_step == d.step + p.delay_steps
    assert det.status()[2].state == CONFIRMED and det.status()[2].changed_step == d.step


@pytest.mark.parametrize("bound", [2.0, 3.0])
def test_a_small_command_confirms_failed_once_the_efficiency_bound_is_reached(bound):
    # At 10 N the efficiency bound, not the force bound, decides: n >= (bound sigma / (x e_f))^2
    # samples, 16 at the default 2 sigma and 36 at 3 sigma (0.8 s and 1.8 s at 20 Hz).
    det = detector(use_motion=False, failed_bound=bound)
    p = det.params
    x, k_fault = 10.0, 50
    commands = [np.array([40.0, -30.0, x, 20.0])] * 120
    forces = [c.copy() for c in commands]
    for f in forces[k_fault:]:
        f[2] = 0.0
    found = feed(det, commands, forces)
    n = math.ceil((bound * p.feedback_std / (x * p.failed_efficiency)) ** 2)
    assert n == {2.0: 16, 3.0: 36}[bound]
    assert [(d.index, d.kind, d.step) for d in found] == [(2, "failed", k_fault + n - 1)]


def test_onset_after_nan_feedback_is_the_fault_step():
    # Healthy feedback, then NaN feedback, then the failure: the onset is the fault's step,
    # not the step at which the NaN stretch began.
    det = detector(use_motion=False)
    u = np.array([40.0, -30.0, 50.0, 20.0])
    k_nan, k_fault, steps = 100, 130, 200
    forces = []
    for k in range(steps):
        f = u.copy()
        if k_nan <= k < k_fault:
            f[:] = math.nan
        elif k >= k_fault:
            f[2] = 0.0
        forces.append(f)
    found = feed(det, [u] * steps, forces)
    assert [(d.index, d.kind, d.onset) for d in found] == [(2, "failed", k_fault)]


def test_steps_without_feedback_do_not_bring_back_old_samples():
    # A failure at a small command (16 samples to confirm), then a stretch of steps without any
    # feedback, more than a window after the start: what those steps held a window ago (a healthy
    # thruster) is not fitted; the failure is confirmed from its own samples, onset at the fault.
    det = detector(use_motion=False)
    p = det.params
    u = np.array([40.0, -30.0, 10.0, 20.0])
    k_fault = p.window + 40
    k_gap, k_back = k_fault + 8, k_fault + 30
    forces = []
    for k in range(k_fault + 80):
        f = u.copy()
        if k >= k_fault:
            f[2] = 0.0
        forces.append(None if k_gap <= k < k_back else f)
    found = feed(det, [u] * len(forces), forces)
    assert [(d.index, d.kind, d.onset) for d in found] == [(2, "failed", k_fault)]
    assert found[0].step == k_back + 16 - 8 - 1


def sinusoid(steps, amplitude=80.0, period=8.0, phase=0.0):
    t = np.arange(steps) * DT
    base = amplitude * np.sin(2 * np.pi * t / period + phase)
    return [np.array([base[k], -0.5 * base[k], 0.7 * base[k] + 10.0, 20.0]) for k in range(steps)]


@pytest.mark.parametrize("efficiency", [0.3, 0.6, 0.85])
def test_efficiency_estimate_converges_to_the_true_value(efficiency):
    rng = np.random.default_rng(4)
    det = detector(use_motion=False)
    commands = sinusoid(1200)
    k_fault = 200
    forces = []
    for k, u in enumerate(commands):
        f = np.clip(u, -150, 150) + rng.normal(0.0, 2.0, N)
        if k >= k_fault:
            f[2] = efficiency * np.clip(u[2], -150, 150) + rng.normal(0.0, 2.0)
        forces.append(f)
    found = feed(det, commands, forces)
    assert [(d.index, d.kind) for d in found] == [(2, "degraded")]
    assert abs(found[0].efficiency - efficiency) < 0.03
    assert found[0].step - k_fault < 3.0 / DT


def test_stuck_thruster_is_told_from_a_degraded_one():
    rng = np.random.default_rng(5)
    det = detector(use_motion=False)
    commands = sinusoid(800)
    forces = []
    for k, u in enumerate(commands):
        f = np.clip(u, -150, 150) + rng.normal(0.0, 2.0, N)
        if k >= 300:
            f[0] = 70.0 + rng.normal(0.0, 2.0)
        forces.append(f)
    found = feed(det, commands, forces)
    assert [(d.index, d.kind) for d in found] == [(0, "stuck")]
    assert abs(found[0].force - 70.0) < 2.0


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), sigma=st.floats(0.0, 2.0), scale=st.floats(0.0, 150.0))
def test_no_detection_in_random_fault_free_feedback(seed, sigma, scale):
    """Random-walk commands (saturating often) with feedback noise up to the assumed 2 N: no alarm."""
    rng = np.random.default_rng(seed)
    det = detector(use_motion=False)
    u = np.zeros(N)
    for _ in range(4000):
        u = u + rng.normal(0.0, 0.1 * scale + 1e-3, N)
        u = np.clip(u, -250.0, 250.0)
        f = np.clip(u, -150, 150) + rng.normal(0.0, sigma, N)
        assert det.step(u, f) == []
    assert all(s.state == OK for s in det.status())


def test_bad_input_never_detects_and_is_counted():
    det = detector()
    u = np.array([40.0, -30.0, 50.0, 20.0])
    bad = [
        (u, [math.nan] * N),
        (u, [0.0] * 3),
        (u, [math.inf, 0, 0, 0]),
        ([math.nan] * N, u),
        (u[:3], u),
        (u, np.zeros(N) + math.nan),
    ]
    for k in range(300):
        cmd, f = bad[k % len(bad)]
        assert det.step(cmd, f, (0, 0, 0), (math.nan, 0, 0), 0.0, 0.0) == []
    assert det.rejected >= 300
    assert set(det.rejected_reasons) >= {
        "f_meas: NaN",
        "f_meas: wrong length",
        "f_meas: not finite",
        "u_cmd: wrong length",
    }
    assert all(s.state == OK for s in det.status())


def test_out_of_range_parameters_name_the_parameter():
    with pytest.raises(ConfigError, match="cusum_threshold"):
        DetectorParams(cusum_threshold=-1.0)
    with pytest.raises(ConfigError, match="forgetting"):
        DetectorParams(forgetting=1.5)
    with pytest.raises(ConfigError, match="min_samples"):
        DetectorParams(min_samples=500, window=400)


# ---------------------------------------------------------------- the reference loop

BASE = load_scenario(CONFIG_DIR / "scenarios" / "paper-1-nominal-aw.yaml")


def scenario(faults=(), noise=2.0, present=True, duration=60.0, detection=True, **kw):
    return dataclasses.replace(
        BASE,
        duration=duration,
        faults=tuple(faults),
        feedback=Feedback(present, noise, 7),
        fault_detection=detection,
        **kw,
    )


def fault(kind="failed", index=2, t=25.0, **kw):
    return Fault(t, VEHICLE.thrusters.names[index], index, False, True, kind, **kw)


def run(sc, **kw):
    loop = ClosedLoop(sc, **kw)
    rows = [loop.step() for _ in range(sc.steps)]
    return loop, rows


@pytest.mark.parametrize("present", [True, False], ids=["feedback", "motion-only"])
def test_unannounced_failure_is_found_accommodated_and_the_vehicle_holds(present):
    sc = scenario([fault()], present=present, duration=100.0)
    loop, rows = run(sc)
    k_fault = sc.step_of(25.0)
    assert len(loop.accommodated) == 1
    d = loop.accommodated[0]
    assert (d.index, d.kind) == (2, "failed")
    assert d.channel == ("feedback" if present else "motion")
    assert (d.step - k_fault) * sc.dt < (1.0 if present else 5.0)
    # From the effective step on, the allocator commands the failed thruster 0 N; before, it did not.
    u_cmd = np.array([r[0].u for r in rows])
    assert np.all(u_cmd[d.effective_step :, 2] == 0.0)
    assert np.any(u_cmd[k_fault : d.effective_step, 2] != 0.0)
    healthy = np.array([r[2] for r in rows])
    assert healthy[d.effective_step - 1, 2] and not healthy[d.effective_step, 2]
    # ... and it holds its set-point afterwards.
    n, e, psi = loop.plant.eta
    assert math.hypot(n - 20.0, e - 20.0) < 0.1 and abs(math.remainder(psi - math.pi / 2, 2 * math.pi)) < 0.01


def test_stuck_accommodation_subtracts_the_held_force():
    sc = scenario([fault("stuck", index=1, force=60.0)], duration=80.0)
    loop, rows = run(sc)
    assert [(d.index, d.kind) for d in loop.accommodated] == [(1, "stuck")]
    d = loop.accommodated[0]
    assert abs(d.force - 60.0) < 2.0
    # After the swap the others' forces plus the estimated stuck one give tau_d: the held force
    # is counted, not lost (what acts differs from tau_d only by the estimate's error).
    B = VEHICLE.thrusters.B
    for alloc, u_applied, _ in rows[d.effective_step :]:
        assert alloc.u[1] == 0.0 and u_applied[1] == 60.0
        believed = np.array(u_applied)
        believed[1] = d.force
        np.testing.assert_allclose(B @ believed, alloc.tau_d, atol=1e-6)


def test_degraded_accommodation_uses_the_estimated_efficiency():
    sc = scenario([fault("degraded", index=0, efficiency=0.5)], duration=80.0)
    loop, _ = run(sc)
    # Saturated at first (a steady command): possibly taken out while the kind is open, then degraded.
    assert {d.index for d in loop.accommodated} == {0}
    assert [d.kind for d in loop.accommodated if not d.provisional] == ["degraded"]
    assert loop.accommodated[-1].kind == "degraded"
    e = loop.allocator.effectiveness
    assert abs(e[0] - 0.5) < 0.05 and e[1:] == (1.0, 1.0, 1.0)


def test_paper_run_is_unchanged_without_detection():
    loop_a, rows_a = run(scenario(noise=0.0, detection=False, duration=40.0))
    loop_b, rows_b = run(scenario(noise=0.0, detection=True, duration=40.0))
    assert loop_b.detector.detections == []
    assert [r[0].u for r in rows_a] == [r[0].u for r in rows_b]


def test_fault_free_closed_loop_with_noise_and_set_point_steps_never_alarms():
    rng = np.random.default_rng(11)
    from dp_core.config import Setpoint
    from dp_core.kinematics import as_transmitted

    setpoints = [Setpoint(0.0, (0.0, 0.0, 0.0))]
    for t in range(15, 600, 15):
        setpoints.append(
            Setpoint(
                float(t), (rng.uniform(-20, 20), rng.uniform(-20, 20), as_transmitted(rng.uniform(-math.pi, math.pi)))
            )
        )
    sc = scenario(noise=2.0, duration=600.0, setpoints=tuple(setpoints))
    loop, _ = run(sc)
    assert loop.detector.detections == []


def test_accommodation_allocates_around_a_stuck_force():
    acc = Accommodation(VEHICLE.allocator())
    acc.set(2, 0.0, 40.0)
    a = acc.allocate((100.0, -50.0, 10.0))
    B = VEHICLE.thrusters.B
    assert a.u[2] == 0.0
    np.testing.assert_allclose(B @ np.array(a.u) + B[:, 2] * 40.0, a.tau_d, atol=1e-9)
    np.testing.assert_allclose(a.tau_d, a.tau_uc, atol=1e-9)  # small enough: nothing scaled
