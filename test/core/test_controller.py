"""The motion controller of Figs. 2-4: P position loop, PI velocity loop in anti-windup form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dp_core.controller import ControllerGains, MotionController
from dp_core.errors import ConfigError, InputError
from dp_core.kinematics import rotated_error, rotation, wrap_angle

from .independent import rk4

TABLE1 = ControllerGains(K_p=(1718.0, 2160.0, 1894.0), T_I=(0.6077, 0.7077, 0.2513), P=(0.3258, 0.2798, 0.7879))
DT = 0.05


def rk4_filter(x0, tau_d, T_I, dt, steps=2000):
    """Fine RK4 integration of T_I x_dot = tau_d - x with tau_d held."""
    tau_d = np.array(tau_d, dtype=float)
    T = np.array(T_I, dtype=float)
    return rk4(lambda x: (tau_d - x) / T, x0, dt / steps, steps)


@pytest.mark.parametrize("dt", [0.01, 0.05, 0.3])
def test_zoh_filter_update_matches_fine_integration(dt):
    c = MotionController(TABLE1, dt)
    x0 = (120.0, -80.0, 15.0)
    tau_d = (-150.0, 300.0, -40.0)
    c.reset(x0)
    c.update(tau_d)
    want = rk4_filter(x0, tau_d, TABLE1.T_I, dt)
    np.testing.assert_allclose(c.x, want, rtol=0, atol=1e-9)
    a = np.exp(-dt / np.array(TABLE1.T_I))
    np.testing.assert_allclose(c.x, a * np.array(x0) + (1 - a) * np.array(tau_d), rtol=1e-15, atol=1e-12)
    np.testing.assert_array_equal(c.state, np.array(c.x))


def test_filter_converges_to_held_tau_d():
    c = MotionController(TABLE1, DT)
    for _ in range(400):  # 20 s >> T_I
        c.update((100.0, -50.0, 7.0))
    np.testing.assert_allclose(c.x, (100.0, -50.0, 7.0), rtol=1e-12)


def test_unconstrained_loop_is_the_pi_of_eq14():
    """tau_d = tau_uc: x_k = k (1 - a) K_p e_v, tau_uc,k = K_p e_v + x_k (integral gain K_p / T_I)."""
    c = MotionController(TABLE1, DT)
    eta_ref, eta, nu = (2.0, -1.0, 0.3), (0.5, 0.5, 0.1), (0.1, -0.05, 0.02)
    e_p = np.array(rotated_error(eta_ref, eta))
    e_v = np.array(TABLE1.P) * e_p - np.array(nu)
    K_p = np.array(TABLE1.K_p)
    a = np.exp(-DT / np.array(TABLE1.T_I))
    for k in range(1, 101):
        tau_uc = c.demand(eta_ref, eta, nu)
        np.testing.assert_allclose(tau_uc, K_p * e_v + (k - 1) * (1 - a) * K_p * e_v, rtol=1e-12)
        c.update(tau_uc)
        np.testing.assert_allclose(c.x, k * (1 - a) * K_p * e_v, rtol=1e-12)
    # With a fine step the loop is the continuous PI K_p (T_I s + 1) / (T_I s):
    # a constant e_v gives tau(t) = K_p e_v (1 + t / T_I).
    fine = MotionController(TABLE1, 1e-4)
    for _ in range(10_000):  # 1 s
        fine.update(fine.demand(eta_ref, eta, nu))
    np.testing.assert_allclose(fine.demand(eta_ref, eta, nu), K_p * e_v * (1 + 1.0 / np.array(TABLE1.T_I)), rtol=1e-3)


def test_anti_windup_filter_tracks_tau_d_not_tau_uc():
    """With tau_d = alpha tau_uc, x is driven by the scaled force: it cannot wind up past it."""
    c = MotionController(TABLE1, DT)
    eta_ref, eta, nu = (20.0, 20.0, math.pi / 2), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    for _ in range(2000):
        tau_uc = c.demand(eta_ref, eta, nu)
        tau_d = tuple(0.01 * t for t in tau_uc)
        c.update(tau_d)
    # the fixed point of x = 0.01 (K_p e_v + x) is x = 0.01 K_p e_v / 0.99: bounded
    e_v = np.array(TABLE1.P) * np.array(rotated_error(eta_ref, eta))
    np.testing.assert_allclose(c.x, 0.01 * np.array(TABLE1.K_p) * e_v / 0.99, rtol=1e-9)


def test_demand_composition():
    c = MotionController(TABLE1, DT)
    c.reset((10.0, 20.0, 30.0))
    eta_ref, eta, nu = (1.0, 2.0, 0.5), (0.0, 0.0, 0.2), (0.3, 0.1, -0.1)
    tau = c.demand(eta_ref, eta, nu)
    e_p = rotation(eta[2]).T @ (np.array(eta_ref) - np.array(eta))
    nu_ref = np.array(TABLE1.P) * e_p
    np.testing.assert_allclose(c.nu_ref, nu_ref, rtol=1e-14)
    np.testing.assert_allclose(tau, np.array(TABLE1.K_p) * (nu_ref - nu) + (10.0, 20.0, 30.0), rtol=1e-14)


@pytest.mark.parametrize(
    "psi_deg, d_ne, body",
    [
        (90.0, (1.0, 0.0), (0.0, -1.0)),  # north error seen heading east: to port (negative sway)
        (90.0, (0.0, 1.0), (1.0, 0.0)),  # east error seen heading east: ahead
        (0.0, (1.0, 0.0), (1.0, 0.0)),
        (0.0, (0.0, 1.0), (0.0, 1.0)),  # east is starboard when heading north
        (180.0, (1.0, 0.0), (-1.0, 0.0)),  # north error heading south: astern
        (-90.0, (1.0, 0.0), (0.0, 1.0)),  # north error heading west: starboard
    ],
)
def test_position_error_is_rotated_into_the_body_frame(psi_deg, d_ne, body):
    psi = math.radians(psi_deg)
    eta = (3.0, -4.0, psi)
    eta_ref = (3.0 + d_ne[0], -4.0 + d_ne[1], psi)
    e = rotated_error(eta_ref, eta)
    np.testing.assert_allclose(e, (*body, 0.0), atol=1e-15)
    c = MotionController(TABLE1, DT)
    c.demand(eta_ref, eta, (0.0, 0.0, 0.0))
    np.testing.assert_allclose(c.nu_ref, (TABLE1.P[0] * body[0], TABLE1.P[1] * body[1], 0.0), atol=1e-15)


def test_yaw_error_is_wrapped():
    eta_ref = (0.0, 0.0, math.radians(179.0))
    eta = (0.0, 0.0, math.radians(-179.0))
    e = rotated_error(eta_ref, eta)
    assert e[2] == pytest.approx(math.radians(-2.0), abs=1e-12)
    c = MotionController(TABLE1, DT)
    c.demand(eta_ref, eta, (0.0, 0.0, 0.0))
    assert c.nu_ref[2] == pytest.approx(TABLE1.P[2] * math.radians(-2.0), abs=1e-12)
    # and the other way round
    assert rotated_error(eta, eta_ref)[2] == pytest.approx(math.radians(2.0), abs=1e-12)


@pytest.mark.parametrize(
    "angle, want",
    [
        (0.0, 0.0),
        (math.pi, math.pi),
        (-math.pi, math.pi),
        (3 * math.pi, math.pi),
        (-3 * math.pi, math.pi),
        (2 * math.pi, 0.0),
        (math.radians(358.0), math.radians(-2.0)),
        (math.radians(-190.0), math.radians(170.0)),
    ],
)
def test_wrap_angle_range(angle, want):
    got = wrap_angle(angle)
    assert -math.pi < got <= math.pi
    assert got == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize(
    "which, name",
    [(0, "eta_ref"), (1, "eta"), (2, "nu")],
)
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_inputs_raise_input_error_naming_the_argument(which, name, bad):
    args = [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)]
    args[which] = (0.0, bad, 0.0)
    c = MotionController(TABLE1, DT)
    with pytest.raises(InputError) as info:
        c.demand(*args)
    assert str(info.value).split()[0] == name
    assert c.x == (0.0, 0.0, 0.0)


def test_update_rejects_non_finite_tau_d_and_keeps_state():
    c = MotionController(TABLE1, DT)
    c.reset((1.0, 2.0, 3.0))
    with pytest.raises(InputError) as info:
        c.update((math.nan, 0.0, 0.0))
    assert "tau_d" in str(info.value)
    assert c.x == (1.0, 2.0, 3.0)


def test_wrong_shape_inputs_raise_input_error():
    c = MotionController(TABLE1, DT)
    with pytest.raises(InputError):
        c.demand((0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    with pytest.raises(InputError):
        c.reset((0.0, 0.0))


@pytest.mark.parametrize("dt", [0.0, -0.1, math.nan])
def test_bad_dt_is_refused(dt):
    with pytest.raises(ConfigError):
        MotionController(TABLE1, dt)


@pytest.mark.parametrize("field", ["K_p", "T_I", "P"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan])
def test_gains_must_be_positive(field, value):
    kwargs = dict(K_p=TABLE1.K_p, T_I=TABLE1.T_I, P=TABLE1.P)
    kwargs[field] = (kwargs[field][0], value, kwargs[field][2])
    with pytest.raises(ConfigError) as info:
        ControllerGains(**kwargs)
    assert f"sway.{field}" in str(info.value)
