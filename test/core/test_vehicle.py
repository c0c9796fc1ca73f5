"""The low-speed vehicle model, eqs. (1), (5) and (22), and its RK4 integration."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dp_core.errors import ConfigError, InputError
from dp_core.integrator import rk4
from dp_core.vehicle import Current, VehicleModel, Wind, WindCoefficients, WindLoad

from .conftest import HYPOTHESIS
from .independent import vehicle_rk4

# Table 1 read with T_v and K_v swapped (NOTES §1).
T_V = (3.0384, 3.5383, 1.2564)
K_V = (0.0105, 0.0083, 0.0095)
NOTES_MASS = (289.4, 426.3, 132.3)
NOTES_DAMPING = (95.24, 120.5, 105.3)
#: A surface vehicle's wind data (test_wind's workboat).
COEFF = WindCoefficients(area_frontal=10.0, area_lateral=25.0, length=12.0, c_x=0.6, c_y=0.8, c_n=0.1)


@pytest.fixture
def model() -> VehicleModel:
    return VehicleModel.from_time_constants(T_V, K_V)


def test_from_time_constants_matches_notes_table(model):
    for got, want in zip(model.mass, NOTES_MASS):
        assert got == pytest.approx(want, rel=1e-3)
    for got, want in zip(model.damping, NOTES_DAMPING):
        assert got == pytest.approx(want, rel=1e-3)
    # and the model gives back the first-order parameters it was built from
    np.testing.assert_allclose(model.T_v, T_V, rtol=1e-14)
    np.testing.assert_allclose(model.K_v, K_V, rtol=1e-14)
    np.testing.assert_allclose(model.M, np.diag(model.mass))
    np.testing.assert_allclose(model.D, np.diag(model.damping))


@pytest.mark.parametrize(
    "T_v, K_v", [((0.0, 1.0, 1.0), K_V), (T_V, (0.01, -0.1, 0.01)), ((1.0, 1.0), K_V), (T_V, (0.01, 0.01, math.nan))]
)
def test_from_time_constants_rejects_bad_values(T_v, K_v):
    with pytest.raises(ConfigError):
        VehicleModel.from_time_constants(T_v, K_v)


def test_non_positive_mass_rejected():
    with pytest.raises(ConfigError) as info:
        VehicleModel((289.0, -1.0, 132.0), (95.0, 120.0, 105.0))
    assert "mass.sway" in str(info.value)


MODEL = VehicleModel.from_time_constants(T_V, K_V)
STATE = st.tuples(
    *(st.floats(-lim, lim) for lim in (30.0, 30.0, math.pi, 3.0, 3.0, 1.5))
)  # n, e (m), psi (rad), u, v (m/s), r (rad/s)
FORCE = st.tuples(st.floats(-400.0, 400.0), st.floats(-400.0, 400.0), st.floats(-400.0, 400.0))
CURRENT = st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))


@HYPOTHESIS
@given(x=STATE, tau=FORCE, vc=CURRENT, dt=st.floats(0.001, 0.5), substeps=st.integers(1, 12))
def test_integrate_is_a_textbook_rk4_of_eqs_1_and_5(x, tau, vc, dt, substeps):
    got = MODEL.integrate(x, tau, dt, substeps, vc)
    want = vehicle_rk4(MODEL.mass, MODEL.damping, x, tau, dt, substeps, vc)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


@HYPOTHESIS
@given(
    rows=st.lists(st.tuples(STATE, FORCE, CURRENT, st.booleans()), min_size=1, max_size=6),
    wind_speed=st.floats(0.0, 25.0),
    wind_direction=st.floats(-math.pi, math.pi),
)
def test_rk4_on_the_rows_arrays_is_rk4_on_each_row(rows, wind_speed, wind_direction):
    """The batch simulation's call (arrays, one entry per row) and the single run's (floats) agree row by row.

    Rows with and without wind in one call: a row without wind has zero load terms, as the batch gives it.
    """
    load = WindLoad(COEFF, Wind(wind_speed, wind_direction)).terms
    calm = (0.0, 0.0, 0.0, 1.0, 0.0)
    x = np.array([r[0] for r in rows]).T
    tau = np.array([r[1] for r in rows]).T
    vc = np.array([r[2] for r in rows]).T
    wind = np.array([load if r[3] else calm for r in rows]).T
    h, n = 0.005, 10
    got = rk4(tuple(x), tuple(tau), h, n, MODEL.mass, MODEL.damping, tuple(vc), tuple(wind), np.cos, np.sin)
    for i, (xi, ti, ci, windy) in enumerate(rows):
        want = rk4(xi, ti, h, n, MODEL.mass, MODEL.damping, ci, load if windy else None)
        np.testing.assert_allclose([g[i] for g in got], want, rtol=1e-13, atol=1e-13)


def test_step_agrees_with_integrate_and_derivative(model):
    current = Current(0.4, math.radians(30.0))
    eta, nu, tau = (1.0, -2.0, 0.3), (0.2, -0.1, 0.05), (50.0, -20.0, 5.0)
    eta1, nu1 = model.step(eta, nu, tau, 0.1, substeps=4, current=current)
    x1 = model.integrate(eta + nu, tau, 0.1, 4, current.ned)
    np.testing.assert_array_equal(np.concatenate([eta1, nu1]), x1)
    eta_dot, nu_dot = model.derivative(eta, nu, tau, current)
    np.testing.assert_allclose(np.concatenate([eta_dot, nu_dot]), model._rhs(eta + nu, tau, current.ned), rtol=1e-15)


def test_derivative_is_eq_1_and_5_by_hand(model):
    psi = math.radians(60.0)
    current = Current(0.5, math.radians(20.0))
    eta, nu, tau = (0.0, 0.0, psi), (0.3, -0.2, 0.1), (40.0, 30.0, -5.0)
    eta_dot, nu_dot = model.derivative(eta, nu, tau, current)
    R = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
    np.testing.assert_allclose(eta_dot, R @ np.array(nu), rtol=1e-14)
    nu_c = current.body(psi)
    want = np.linalg.solve(model.M, np.array(tau) - model.D @ (np.array(nu) - nu_c))
    np.testing.assert_allclose(nu_dot, want, rtol=1e-13, atol=1e-15)


def test_surge_step_response_is_first_order(model):
    """G_v = K_v / (T_v s + 1): u(t) = K_v X (1 - exp(-t/T_v)); n(t) its integral."""
    X = 100.0
    dt = 0.05
    eta, nu = np.zeros(3), np.zeros(3)
    T, K = T_V[0], K_V[0]
    for k in range(1, 241):  # 12 s, about 4 time constants
        eta, nu = model.step(eta, nu, (X, 0.0, 0.0), dt, substeps=10)
        t = k * dt
        u = K * X * (1.0 - math.exp(-t / T))
        n = K * X * (t - T * (1.0 - math.exp(-t / T)))
        assert nu[0] == pytest.approx(u, abs=1e-8)
        assert eta[0] == pytest.approx(n, abs=1e-8)
        assert nu[1] == 0.0 and nu[2] == 0.0 and eta[1] == 0.0 and eta[2] == 0.0
    # steady state of (22) is K_v X
    assert K * X == pytest.approx(1.05)


@pytest.mark.parametrize("dof", [1, 2])
def test_sway_and_yaw_steps_are_first_order(model, dof):
    tau = [0.0, 0.0, 0.0]
    tau[dof] = 20.0
    nu = np.zeros(3)
    eta = np.zeros(3)
    for _ in range(1, 41):
        eta, nu = model.step(eta, nu, tau, 0.05, substeps=10)
    t = 40 * 0.05
    want = K_V[dof] * tau[dof] * (1.0 - math.exp(-t / T_V[dof]))
    if dof == 2:
        assert nu[2] == pytest.approx(want, abs=1e-9)
    else:
        # at psi = 0 a pure sway force moves the vehicle east only (until it turns)
        assert nu[1] == pytest.approx(want, abs=1e-9)
        assert eta[0] == 0.0 and eta[2] == 0.0 and eta[1] > 0.0


def test_current_body_velocity():
    V, beta = 0.5, math.radians(20.0)
    c = Current(V, beta)
    np.testing.assert_allclose(c.ned, (V * math.cos(beta), V * math.sin(beta)), rtol=1e-15)
    np.testing.assert_allclose(c.body(0.0), [V * math.cos(beta), V * math.sin(beta), 0.0], atol=1e-15)
    # heading into the current: all surge
    np.testing.assert_allclose(c.body(beta), [V, 0.0, 0.0], atol=1e-15)
    # current from the vehicle's left to right (toward starboard): positive sway
    np.testing.assert_allclose(c.body(beta - math.pi / 2), [0.0, V, 0.0], atol=1e-15)
    np.testing.assert_allclose(c.body(beta + math.pi / 2), [0.0, -V, 0.0], atol=1e-15)
    for psi in np.linspace(-4, 4, 17):
        assert np.linalg.norm(c.body(psi)) == pytest.approx(V, rel=1e-14)
    np.testing.assert_array_equal(Current().body(1.0), [0.0, 0.0, 0.0])


def test_current_rejects_negative_speed():
    with pytest.raises(ConfigError):
        Current(-0.1, 0.0)
    with pytest.raises(ConfigError):
        Current(0.1, math.nan)


@pytest.mark.parametrize("psi_deg", [0.0, 37.0, -120.0])
def test_zero_thrust_vehicle_drifts_with_the_current(model, psi_deg):
    V, beta = 0.5, math.radians(20.0)
    current = Current(V, beta)
    eta, nu = np.array([0.0, 0.0, math.radians(psi_deg)]), np.zeros(3)
    for _ in range(200):  # 100 s, > 28 surge/sway time constants
        eta, nu = model.step(eta, nu, (0.0, 0.0, 0.0), 0.5, substeps=10, current=current)
    np.testing.assert_allclose(nu, current.body(eta[2]), atol=1e-9)
    eta_dot, _ = model.derivative(eta, nu, (0.0, 0.0, 0.0), current)
    np.testing.assert_allclose(eta_dot, [V * math.cos(beta), V * math.sin(beta), 0.0], atol=1e-9)
    # and over one more second it moves by the current's NED velocity
    eta2, _ = model.step(eta, nu, (0.0, 0.0, 0.0), 1.0, substeps=10, current=current)
    np.testing.assert_allclose(eta2 - eta, [V * math.cos(beta), V * math.sin(beta), 0.0], atol=1e-9)
    assert eta[2] == pytest.approx(math.radians(psi_deg), abs=1e-15)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(eta=(math.nan, 0.0, 0.0)), "eta"),
        (dict(eta=(0.0, 0.0)), "eta"),
        (dict(nu=(0.0, math.inf, 0.0)), "nu"),
        (dict(nu=np.zeros((3, 1))), "nu"),
        (dict(tau=(0.0, 0.0, math.nan)), "tau"),
        (dict(tau=(1.0, 2.0, 3.0, 4.0)), "tau"),
        (dict(tau="abc"), "tau"),
    ],
)
def test_step_rejects_bad_vectors_naming_the_argument(model, kwargs, name):
    args = dict(eta=(0.0, 0.0, 0.0), nu=(0.0, 0.0, 0.0), tau=(0.0, 0.0, 0.0), dt=0.05)
    args.update(kwargs)
    with pytest.raises(InputError) as info:
        model.step(**args)
    assert str(info.value).split()[0] == name


@pytest.mark.parametrize("dt", [0.0, -0.05, math.nan, math.inf])
def test_step_rejects_bad_dt(model, dt):
    with pytest.raises(ValueError) as info:
        model.step((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), dt)
    assert "dt" in str(info.value)


@pytest.mark.parametrize("substeps", [0, -1, 1.5])
def test_step_rejects_bad_substeps(model, substeps):
    with pytest.raises(ValueError) as info:
        model.step((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.05, substeps=substeps)
    assert "substeps" in str(info.value)
