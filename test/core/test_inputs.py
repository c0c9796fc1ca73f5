"""Input checks of dp_core.inputs and the core fixes that fuzzing the live graph called for."""

from __future__ import annotations

import math

import pytest

from dp_core import inputs
from dp_core.accommodation import Accommodation
from dp_core.config import DEFAULT_VEHICLE, load_controller, load_vehicle
from dp_core.controller import MotionController
from dp_core.errors import ConfigError, InputError
from dp_core.plant import Plant, ThrusterFault

VEHICLE = load_vehicle(DEFAULT_VEHICLE)
HUGE = (1e308, -1e308, 1.7976931348623157e308)


@pytest.mark.parametrize("tau", [(1e308, 1e308, 1e308), (1e308, -1e308, 0.0), (0.0, 0.0, 1.7976931348623157e308)])
def test_allocator_refuses_a_demand_that_would_overflow_to_a_nan_command(tau):
    # Before the fix (1e308, 1e308, 1e308) gave u = (0, -0, NaN, 0): a NaN thruster command.
    with pytest.raises(InputError, match="exceeds"):
        VEHICLE.allocator().allocate(tau)


@pytest.mark.parametrize("method", ["scaled", "clipped", "qp", "direct"])
def test_every_method_keeps_a_demand_at_the_limit_within_the_thrusters(method):
    from dp_core.config import with_method

    allocator = with_method(VEHICLE, method).allocator()
    for tau in (
        (inputs.DEMAND_LIMIT, -inputs.DEMAND_LIMIT, 0.0),
        (-inputs.DEMAND_LIMIT, 0.0, inputs.DEMAND_LIMIT),
        (5e-324,) * 3,
    ):
        u = allocator.allocate(tau).u
        assert all(math.isfinite(f) and -150.0 - 1e-9 <= f <= 150.0 + 1e-9 for f in u), (tau, u)


def test_controller_demand_overflow_is_an_input_error_not_an_infinite_tau():
    gains = load_controller(vehicle=VEHICLE).gains
    controller = MotionController(gains, 0.05)
    # Before the fix: (inf, nan, 0.0) and (-inf, 0.0, 0.0) went out as tau_uc.
    with pytest.raises(InputError, match="overflowed"):
        controller.demand((1e308, 0.0, 0.0), (-1e308, 0.0, 0.0), (0.0, 0.0, 0.0))
    with pytest.raises(InputError, match="overflowed"):
        controller.demand((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1e308, 0.0, 0.0))
    assert all(math.isfinite(v) for v in controller.demand((1.0, 2.0, 0.1), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))


@pytest.mark.parametrize("value", [*HUGE, 1.0e6 * (1 + 1e-12), math.nan, math.inf])
def test_position_beyond_the_limit_or_not_finite_is_refused(value):
    with pytest.raises(InputError):
        inputs.check_position("set-point", value, 0.0)
    with pytest.raises(InputError):
        inputs.check_state((0.0, value, 0.0), (0.0, 0.0, 0.0))


def test_states_and_demands_inside_the_limits_pass():
    inputs.check_position("set-point", -1.0e6, 1.0e6)
    inputs.check_state((1.0e6, -1.0e6, math.pi), (1.0e3, -1.0e3, 5e-324))
    inputs.check_demand((1.0e12, -1.0e12, 0.0))
    inputs.check_wrench("tau_d", (424.26, -424.26, 84.85))


@pytest.mark.parametrize("nu", [(1.0e3 + 1e-9, 0.0, 0.0), (0.0, math.nan, 0.0), (0.0, 0.0, -math.inf)])
def test_velocities_beyond_the_limit_are_refused(nu):
    with pytest.raises(InputError):
        inputs.check_state((0.0, 0.0, 0.0), nu)


def test_frames_accept_the_expected_one_or_none_and_name_a_long_one_briefly():
    inputs.check_frame("", "ned", "set-point")
    inputs.check_frame("ned", "ned", "set-point")
    for bad in ("map", "NED", "ned ", "base_link"):
        with pytest.raises(InputError, match="frame must be 'ned'"):
            inputs.check_frame(bad, "ned", "set-point")
    with pytest.raises(InputError) as info:
        inputs.check_frame("x" * 20000, "ned", "odometry")
    assert "20000 characters" in str(info.value) and len(str(info.value)) < 200


def test_stuck_force_outside_the_limits_is_refused_by_accommodation():
    acc = Accommodation(VEHICLE.allocator())
    e = [1.0, 1.0, 0.0, 1.0]
    assert acc.check(e, [0.0, 0.0, 150.0, 0.0])[1] == [0.0, 0.0, 150.0, 0.0]
    # An estimate from noisy feedback a little past the limit is the limit (a thruster stuck there).
    assert acc.check(e, [0.0, 0.0, 151.0, 0.0])[1] == [0.0, 0.0, 150.0, 0.0]
    assert acc.check(e, [0.0, 0.0, -164.9, 0.0])[1] == [0.0, 0.0, -150.0, 0.0]
    for bad in (165.0 + 1e-6, -1e308, 1e308):
        with pytest.raises(InputError, match="outside the thruster's limits"):
            acc.check(e, [0.0, 0.0, bad, 0.0])
    # A force given for a thruster in use is ignored (only a removed one holds a force), whatever it is.
    assert acc.check(e, [1e308, 0.0, 10.0, 0.0])[1] == [0.0, 0.0, 10.0, 0.0]


def test_stuck_force_outside_the_limits_is_refused_by_the_plant_and_changes_nothing():
    plant = Plant(VEHICLE.model, VEHICLE.thrusters)
    for bad in (1e308, -150.5):
        with pytest.raises(ConfigError, match="stuck force"):
            plant.set_fault(1, ThrusterFault("stuck", bad))
    assert plant.faults == [None] * 4
    plant.set_fault(1, ThrusterFault("stuck", -150.0))
    assert plant.applied_forces([0.0] * 4)[1] == -150.0
    with pytest.raises(ConfigError):
        plant.check_fault(4, None)


def test_counts_are_non_negative_decimal_integers():
    assert inputs.check_counts([("/dp/tau_uc", "12"), ("/dp/sim/odom", " 0 ")]) == {"/dp/tau_uc": 12, "/dp/sim/odom": 0}
    for bad in ("-1", "nan", "", "1e3", "\u0663", "x" * 100):
        with pytest.raises(InputError):
            inputs.check_counts([("/dp/tau_uc", bad)])


def test_per_thruster_arrays_need_one_finite_entry_each():
    inputs.check_per_thruster("allocation", 4, force=[0.0, 1.0, -1.0, 5e-324], healthy=[True] * 4)
    with pytest.raises(InputError, match="4 entries"):
        inputs.check_per_thruster("allocation", 4, force=[0.0] * 3, healthy=[True] * 4)
    with pytest.raises(InputError, match="finite"):
        inputs.check_per_thruster("allocation", 4, force=[0.0, math.nan, 0.0, 0.0])
