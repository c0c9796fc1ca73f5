"""Thruster geometry, the configuration matrix B of eq. (8) and eq. (26) of the paper."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dp_core.config import load_vehicle
from dp_core.errors import ConfigError
from dp_core.thrusters import Thruster, ThrusterConfig, x_configuration

from .conftest import HYPOTHESIS, VEHICLE_YAML

NAMES = ("bow_port", "bow_starboard", "stern_port", "stern_starboard")
L1, L2 = 0.6, 0.4


def eq26() -> np.ndarray:
    """B^T exactly as printed in eq. (26): rows BP, BS, SP, SS."""
    k = math.sqrt(2.0) / 2.0
    return k * np.array(
        [
            [1.0, -1.0, (L1 - L2)],
            [1.0, 1.0, (-L1 + L2)],
            [-1.0, -1.0, (-L1 + L2)],
            [-1.0, 1.0, (L1 - L2)],
        ]
    )


def test_x_configuration_is_eq26_exactly():
    config = x_configuration()
    assert config.names == NAMES
    assert config.B.shape == (3, 4)
    np.testing.assert_allclose(config.B.T, eq26(), rtol=0.0, atol=1e-15)
    # The yaw arm is only (l1 - l2) sqrt(2)/2 = 0.1414 m (NOTES §1).
    np.testing.assert_allclose(np.abs(config.B[2]), 0.1414213562373095, rtol=0, atol=1e-15)


def test_vehicle_yaml_gives_eq26():
    vehicle = load_vehicle(VEHICLE_YAML)
    assert vehicle.thrusters.names == NAMES
    np.testing.assert_allclose(vehicle.thrusters.B.T, eq26(), rtol=0.0, atol=1e-12)
    np.testing.assert_array_equal(vehicle.thrusters.L, [-150.0] * 4)
    np.testing.assert_array_equal(vehicle.thrusters.U, [150.0] * 4)


def test_x_configuration_limits():
    config = x_configuration()
    np.testing.assert_array_equal(config.L, [-150.0] * 4)
    np.testing.assert_array_equal(config.U, [150.0] * 4)
    assert len(config) == 4


def test_x_configuration_positions_follow_notes():
    # NOTES §1: x = +-l2 along the body, y = +-l1 across it, outward diagonals.
    r = math.sqrt(0.5)
    expected = {
        "bow_port": ((0.4, -0.6), (r, -r)),
        "bow_starboard": ((0.4, 0.6), (r, r)),
        "stern_port": ((-0.4, -0.6), (-r, -r)),
        "stern_starboard": ((-0.4, 0.6), (-r, r)),
    }
    for t in x_configuration().thrusters:
        pos, d = expected[t.name]
        np.testing.assert_allclose(t.position, pos, atol=1e-15)
        np.testing.assert_allclose(t.direction, d, atol=1e-15)


coord = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)
angle = st.floats(-math.pi, math.pi, allow_nan=False, allow_infinity=False)


@HYPOTHESIS
@given(st.lists(st.tuples(coord, coord, angle), min_size=3, max_size=8), st.floats(-200.0, 200.0))
def test_columns_are_force_and_moment_of_each_thruster(layout, force):
    """tau = B u, with N = x F_y - y F_x for every thruster, in configuration order."""
    thrusters = tuple(
        Thruster(f"t{i}", (x, y), (math.cos(a), math.sin(a)), -100.0, 100.0) for i, (x, y, a) in enumerate(layout)
    )
    config = ThrusterConfig(thrusters)
    B = config.B
    assert B.shape == (3, len(layout))
    for i, t in enumerate(thrusters):
        x, y = t.position
        cx, cy = t.direction
        np.testing.assert_allclose(B[:, i], [cx, cy, x * cy - y * cx], rtol=0, atol=1e-15)
        # A force u on thruster i alone gives X = F_x, Y = F_y and N = x F_y - y F_x.
        u = np.zeros(len(layout))
        u[i] = force
        F_x, F_y = force * cx, force * cy
        np.testing.assert_allclose(B @ u, [F_x, F_y, x * F_y - y * F_x], rtol=1e-12, atol=1e-12)


def test_column_sign_convention_by_hand():
    # A thruster 1 m forward pushing to starboard turns the bow to starboard: N > 0.
    t = Thruster("bow", (1.0, 0.0), (0.0, 1.0), -1.0, 1.0)
    assert t.column == (0.0, 1.0, 1.0)
    # 1 m to starboard pushing forward turns the bow to port: N < 0.
    t = Thruster("stbd", (0.0, 1.0), (1.0, 0.0), -1.0, 1.0)
    assert t.column == (1.0, 0.0, -1.0)


def test_index_by_name_and_decimal_index():
    config = x_configuration()
    for i, name in enumerate(NAMES):
        assert config.index(name) == i
        assert config.index(str(i)) == i
        assert config.index(i) == i
    assert config.index(" stern_port ") == 2


@pytest.mark.parametrize("bad", ["nope", "4", "-1", "Bow_Port", "", "1.0"])
def test_unknown_thruster_raises_keyerror_listing_names(bad):
    with pytest.raises(KeyError) as info:
        x_configuration().index(bad)
    message = str(info.value)
    for name in NAMES:
        assert name in message


@pytest.mark.parametrize(
    "lower, upper",
    [(10.0, 5.0), (-5.0, -5.0), (10.0, 150.0), (-150.0, -10.0)],
    ids=["L>U", "L==U", "L>0", "U<0"],
)
def test_bad_limits_raise_config_error(lower, upper):
    # 0 N must be commandable (failed thrusters and the watchdog command it).
    with pytest.raises(ConfigError) as info:
        Thruster("t", (0.0, 0.0), (1.0, 0.0), lower, upper)
    assert "thrusters.t" in str(info.value)


@pytest.mark.parametrize(
    "lower, upper", [(0.0, 150.0), (-150.0, 0.0), (-80.0, 200.0)], ids=["L==0", "U==0", "asymmetric"]
)
def test_one_way_and_asymmetric_limits_are_thrusters(lower, upper):
    t = Thruster("t", (0.0, 0.0), (1.0, 0.0), lower, upper)
    assert (t.lower, t.upper) == (lower, upper)


@pytest.mark.parametrize("direction", [(1.0, 1.0), (0.5, 0.0), (0.0, 0.0), (0.9, 0.1)])
def test_non_unit_direction_raises_config_error(direction):
    with pytest.raises(ConfigError) as info:
        Thruster("t", (0.0, 0.0), direction, -1.0, 1.0)
    assert "direction" in str(info.value)


@pytest.mark.parametrize("field", ["position", "direction", "lower", "upper"])
def test_non_finite_values_raise_config_error(field):
    kwargs = dict(name="t", position=(0.0, 0.0), direction=(1.0, 0.0), lower=-1.0, upper=1.0)
    kwargs[field] = (
        (math.nan, 0.0) if field in ("position", "direction") else math.inf * (1 if field == "upper" else -1)
    )
    with pytest.raises(ConfigError):
        Thruster(**kwargs)


def test_duplicate_names_raise_config_error():
    t = x_configuration().thrusters
    renamed = Thruster("bow_port", t[1].position, t[1].direction, t[1].lower, t[1].upper)
    with pytest.raises(ConfigError) as info:
        ThrusterConfig((t[0], renamed, t[2], t[3]))
    assert "bow_port" in str(info.value)
    assert "duplicate" in str(info.value)


def test_too_few_thrusters_raise_config_error():
    with pytest.raises(ConfigError):
        ThrusterConfig(x_configuration().thrusters[:2])


def test_bad_name_raises_config_error():
    with pytest.raises(ConfigError):
        Thruster("not an identifier", (0.0, 0.0), (1.0, 0.0), -1.0, 1.0)
