"""Fault detection in steady station-keeping: nearly constant commands, where stuck and degraded look alike.

Holding position, a thruster is asked for nearly the same force step after
step; a loss of effectiveness there is plain to see (the feedback is short of
the command), but whether the thruster is stuck at that force or degraded to
that fraction of it only shows when the command moves. The detector must
confirm the loss anyway, accommodate it in the way that is safe for the
allocator, and tell the kind once the commands allow.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dp_core.config import CONFIG_DIR, Fault, Setpoint, load_scenario, load_vehicle
from dp_core.fdi import FaultDetector
from dp_core.fdi_params import CONFIRMED, OK, DetectorParams
from dp_core.plant import Feedback
from dp_core.simulation import ClosedLoop
from dp_core.vehicle import Current

VEHICLE = load_vehicle()
DT = 0.05
N = len(VEHICLE.thrusters)
L, U = VEHICLE.thrusters.L, VEHICLE.thrusters.U
#: The target of the issue: confirmed within this long of the fault becoming observable.
LATENCY_S = 5.0
#: Others' steady commands (N) while thruster ``i`` is watched.
HOLD = np.array([19.0, 2.8, -2.8, -19.0])


def detector(**params) -> FaultDetector:
    return FaultDetector(VEHICLE.thrusters, VEHICLE.model, DT, DetectorParams(**params), feedback_present=True)


def hold(det, steps, need, plant, noise, seed):
    """A steady hold against the detector alone, with a stand-in for the allocator's reaction.

    ``need(k)``: the forces (N) the allocator wants from the thrusters at step
    ``k``; it commands ``need / e`` to a thruster it believes has effectiveness
    ``e`` (0: none), counting a stuck one's held force as given. ``plant(k, u)``:
    the forces that act. Returns the detections and the effectiveness in use
    per step.
    """
    rng = np.random.default_rng(seed)
    effectiveness = np.ones(N)
    held = np.zeros(N)
    pending: dict[int, list] = {}
    found, used = [], []
    for k in range(steps):
        for d in pending.pop(k, ()):
            effectiveness[d.index] = d.effectiveness
            held[d.index] = d.force if d.kind == "stuck" else 0.0
        used.append(effectiveness.copy())
        want = np.asarray(need(k), dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(effectiveness > 0.0, want / effectiveness, 0.0)
        u = np.clip(u, L, U)
        f = np.clip(np.asarray(plant(k, u), dtype=float), L, U) + rng.normal(0.0, noise, N)
        for d in det.step(u, f):
            found.append(d)
            pending.setdefault(d.effective_step, []).append(d)
    return found, np.array(used)


def degraded_plant(index, k_fault, e):
    def plant(k, u):
        f = np.array(u, dtype=float)
        if k >= k_fault:
            f[index] *= e
        return f

    return plant


def stuck_plant(index, k_fault, force):
    def plant(k, u):
        f = np.array(u, dtype=float)
        if k >= k_fault:
            f[index] = force
        return f

    return plant


@pytest.mark.parametrize("noise", [2.0, 3.0])
@pytest.mark.parametrize("seed", [1, 2])
def test_degradation_under_a_steady_command_is_confirmed_accommodated_and_refined(noise, seed):
    # bow_port degraded to 0.3 under a steady 19 N command (the others hold theirs).
    k_fault, steps = 200, 200 + int(65.0 / DT)
    det = detector(use_motion=False)
    found, used = hold(det, steps, lambda k: HOLD, degraded_plant(0, k_fault, 0.3), noise, seed)
    assert found, "never confirmed"
    assert {d.index for d in found} == {0}, "a healthy thruster was blamed"
    first = found[0]
    # 19 N against 5.7 N is observable from the fault's first step.
    assert (first.step - k_fault) * DT <= LATENCY_S
    # From the first accommodation on, the allocator never plans with more than the thruster gives.
    assert np.all(used[first.effective_step :, 0] <= 0.3 + 0.05)
    # Once the commands allowed it, the kind and its efficiency are known and in use.
    last = found[-1]
    assert (last.kind, round(last.efficiency, 1)) == ("degraded", 0.3)
    assert used[-1, 0] == pytest.approx(0.3, abs=0.05)
    assert [s.state for s in det.status()] == [CONFIRMED, OK, OK, OK]


@pytest.mark.parametrize("noise", [2.0, 3.0])
@pytest.mark.parametrize("seed", [1, 2])
def test_thruster_stuck_near_its_hold_force_is_confirmed_once_the_command_moves(noise, seed):
    # bow_starboard stuck at 2.8 N during a hold at 2.8 N (not observable), then asked for 150 N
    # after a set-point move: it gives nothing of it and must be taken out of the allocation.
    k_fault, k_move, steps = 200, 400, 400 + int(55.0 / DT)

    def need(k):
        return HOLD if k < k_move else np.array([19.0, 150.0, -2.8, -19.0])

    det = detector(use_motion=False)
    found, used = hold(det, steps, need, stuck_plant(1, k_fault, 2.8), noise, seed)
    assert found, "never confirmed"
    assert {d.index for d in found} == {1}, "a healthy thruster was blamed"
    first = found[0]
    assert k_move <= first.step and (first.step - k_move) * DT <= LATENCY_S
    # Removed from the allocation (failed, or stuck at a few N): nothing planned from it.
    assert np.all(used[first.effective_step :, 1] == 0.0)
    assert found[-1].kind in ("failed", "stuck") and abs(found[-1].force) < 5.0
    assert det.status()[1].state == CONFIRMED


@pytest.mark.parametrize("noise", [2.0, 3.0])
def test_stuck_above_a_steady_command_is_confirmed_as_stuck(noise):
    # A thruster stuck at 70 N while 19 N is asked for: no degradation gives more than asked.
    k_fault, steps = 200, 200 + int(20.0 / DT)
    det = detector(use_motion=False)
    found, used = hold(det, steps, lambda k: HOLD, stuck_plant(0, k_fault, 70.0), noise, 3)
    assert [(d.index, d.kind) for d in found][-1:] == [(0, "stuck")]
    assert (found[0].step - k_fault) * DT <= LATENCY_S
    assert found[-1].force == pytest.approx(70.0, abs=5.0)


@pytest.mark.parametrize("noise", [2.0, 3.0])
def test_healthy_steady_hold_with_noise_never_confirms(noise):
    # Long holds at assorted steady commands, with jitter, at and above the assumed noise.
    rng = np.random.default_rng(17)
    det = detector(use_motion=False)
    for level in rng.uniform(-60.0, 60.0, size=(6, N)):
        for _ in range(int(300.0 / DT)):
            u = np.clip(level + rng.normal(0.0, 0.3, N), L, U)
            assert det.step(u, u + rng.normal(0.0, noise, N)) == []
    assert all(s.state != CONFIRMED for s in det.status())


# ---------------------------------------------------------------- the reference loop

BASE = load_scenario(CONFIG_DIR / "scenarios" / "paper-1-nominal-aw.yaml")
#: A current that leaves bow_port at about 19 N and bow_starboard at about 2.8 N in the hold.
CURRENT = Current(0.377, math.radians(150.0))


def closed_loop(faults, setpoints, noise, seed, duration):
    sc = dataclasses.replace(
        BASE,
        duration=duration,
        faults=tuple(faults),
        setpoints=tuple(setpoints),
        current=CURRENT,
        feedback=Feedback(True, noise, seed),
        fault_detection=True,
    )
    loop = ClosedLoop(sc)
    rows = [loop.step() for _ in range(sc.steps)]
    return sc, loop, rows


HOLD_AT_ORIGIN = (Setpoint(0.0, (0.0, 0.0, 0.0)),)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_closed_loop_degradation_in_a_hold_is_accommodated(seed):
    names = VEHICLE.thrusters.names
    fault = Fault(25.0, names[0], 0, False, True, "degraded", None, 0.3)
    sc, loop, rows = closed_loop([fault], HOLD_AT_ORIGIN, 3.0, seed, 90.0)
    k_fault = sc.step_of(25.0)
    assert loop.accommodated, "never confirmed"
    assert {d.index for d in loop.accommodated} == {0}
    assert (loop.accommodated[0].step - k_fault) * sc.dt <= LATENCY_S
    assert loop.accommodated[-1].kind == "degraded"
    assert loop.allocator.effectiveness[0] == pytest.approx(0.3, abs=0.05)
    n, e, _ = loop.plant.eta
    assert math.hypot(n, e) < 0.1


def test_closed_loop_stuck_then_moved_is_taken_out_of_the_allocation():
    names = VEHICLE.thrusters.names
    fault = Fault(25.0, names[1], 1, False, True, "stuck", 2.8, 0.0)
    setpoints = HOLD_AT_ORIGIN + (Setpoint(30.0, (5.0, 5.0, 0.0)),)
    sc, loop, rows = closed_loop([fault], setpoints, 3.0, 7, 85.0)
    k_move = sc.step_of(30.0)
    assert loop.accommodated, "never confirmed"
    assert {d.index for d in loop.accommodated} == {1}
    first = loop.accommodated[0]
    assert (first.step - k_move) * sc.dt <= LATENCY_S
    assert loop.allocator.effectiveness[1] == 0.0
    assert all(r[0].u[1] == 0.0 for r in rows[first.effective_step :])
    n, e, _ = loop.plant.eta
    assert math.hypot(n - 5.0, e - 5.0) < 0.1


@pytest.mark.parametrize("seed", [4, 5])
def test_fault_free_hold_in_the_closed_loop_never_confirms_with_both_channels(seed):
    """Ten minutes of fault-free hold, feedback noise 3 N, motion channel on: bow_starboard is held at
    about 2.8 N, below the noise. Its motion hypothesis must not gather evidence from the noise that
    its own measured force and the residual share."""
    sc, loop, _ = closed_loop([], HOLD_AT_ORIGIN, 3.0, seed, 600.0)
    assert loop.detector.detections == [], loop.detector.detections
    assert all(s.state != CONFIRMED for s in loop.detector.status())
