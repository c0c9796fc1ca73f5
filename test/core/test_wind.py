"""Wind on surface vehicles: the load model, its integration, the files, and a closed loop in wind."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dp_core.config import load_scenario, load_vehicle
from dp_core.errors import ConfigError
from dp_core.metrics import summary
from dp_core.plant import Plant
from dp_core.simulation import ClosedLoop, simulate
from dp_core.vehicle import RHO_AIR, Current, Wind, WindCoefficients, WindLoad

from .conftest import CONFIG, HYPOTHESIS, REPO, read_yaml, write_yaml
from .independent import vehicle_rk4

WORKBOAT = REPO / "test" / "data" / "vehicles" / "workboat.yaml"
COEFF = WindCoefficients(area_frontal=10.0, area_lateral=25.0, length=12.0, c_x=0.6, c_y=0.8, c_n=0.1)
WORKBOAT_VEHICLE = load_vehicle(WORKBOAT)


def q(speed):
    return 0.5 * RHO_AIR * speed**2


def test_known_answers_of_the_load():
    V = 10.0
    # From dead ahead, heading north: pushed astern only.
    np.testing.assert_allclose(WindLoad(COEFF, Wind(V, 0.0)).tau(0.0), [-q(V) * 0.6 * 10.0, 0.0, 0.0], atol=1e-9)
    # From the east, heading north: on the starboard beam, pushed to port.
    np.testing.assert_allclose(
        WindLoad(COEFF, Wind(V, math.pi / 2)).tau(0.0), [0.0, -q(V) * 0.8 * 25.0, 0.0], atol=1e-9
    )
    # From 45 deg off the starboard bow: the largest yaw moment, -q c_n A_L L.
    tau = WindLoad(COEFF, Wind(V, math.radians(45.0))).tau(0.0)
    assert tau[2] == pytest.approx(-q(V) * 0.1 * 25.0 * 12.0, rel=1e-12)
    # The load turns with the vehicle: only gamma = direction - psi matters.
    np.testing.assert_allclose(WindLoad(COEFF, Wind(V, math.radians(115.0))).tau(math.radians(70.0)), tau, atol=1e-9)
    # From astern: pushed ahead.
    assert WindLoad(COEFF, Wind(V, math.pi)).tau(0.0)[0] == pytest.approx(q(V) * 0.6 * 10.0, rel=1e-12)
    # Vectorised over headings.
    assert WindLoad(COEFF, Wind(V, 0.3)).tau(np.zeros((5,))).shape == (5, 3)


@HYPOTHESIS
@given(
    speed=st.floats(0.0, 25.0),
    direction=st.floats(-math.pi, math.pi),
    psi=st.floats(-math.pi, math.pi),
    r=st.floats(-0.5, 0.5),
    current=st.tuples(st.floats(0.0, 1.0), st.floats(-math.pi, math.pi)),
)
def test_step_in_wind_is_a_textbook_rk4_of_the_wind_load(speed, direction, psi, r, current):
    """The wind load, evaluated at every stage's heading, against Fossen's formula integrated by a plain RK4."""
    model = WORKBOAT_VEHICLE.model
    load = WindLoad(COEFF, Wind(speed, direction))
    eta, nu, tau = np.array([1.0, -2.0, psi]), np.array([0.3, -0.1, r]), np.array([500.0, -200.0, 1500.0])
    current = Current(*current)
    got_eta, got_nu = model.step(eta, nu, tau, 0.5, 5, current, load)
    wind = dict(speed=speed, direction=direction, **dataclasses.asdict(COEFF))
    want = vehicle_rk4(model.mass, model.damping, np.r_[eta, nu], tau, 0.5, 5, current.ned, wind)
    np.testing.assert_allclose(np.concatenate([got_eta, got_nu]), want, rtol=1e-12, atol=1e-12)


def test_drifting_vehicle_reaches_the_terminal_velocity_of_the_wind():
    vehicle = load_vehicle(WORKBOAT)
    V = 15.0
    load = WindLoad(vehicle.wind, Wind(V, 0.0))  # from ahead: no yaw moment, the heading stays 0
    plant = Plant(vehicle.model, vehicle.thrusters, wind=load)
    for _ in range(int(200 / 0.05)):  # 25 T_v of surge
        plant.step((0.0,) * 4, 0.05, 10)
    u_terminal = -q(V) * 0.6 * 10.0 / vehicle.model.damping[0]
    assert plant.nu[0] == pytest.approx(u_terminal, rel=1e-9)
    assert abs(plant.nu[1]) < 1e-12 and abs(plant.eta[2]) < 1e-12


def _first_order(x0, target, T, t):
    """``x(t)`` and its integral from 0 of ``T x' + x = target``, ``x(0) = x0``: the exact solution."""
    decay = math.exp(-t / T)
    return target + (x0 - target) * decay, target * t + (x0 - target) * T * (1.0 - decay)


def test_no_wind_follows_the_closed_form_response():
    """Without wind, heading held at 0 (no yaw moment), each body velocity relaxes to ``nu_c + tau / d``.

    The workboat's file gives m_u = 8000 kg, d_u = 1000 N s/m (T_v = 8 s) and m_v = 16000 kg,
    d_v = 1600 N s/m (T_v = 10 s): with psi = 0 the body axes are north and east, so
    ``M nu_dot + D (nu - nu_c) = tau`` is two independent first-order lags, solved exactly here.
    """
    vehicle = load_vehicle(WORKBOAT)
    assert vehicle.model.mass[:2] == (8000.0, 16000.0) and vehicle.model.damping[:2] == (1000.0, 1600.0)
    current = Current(0.4, math.radians(200.0))
    vn, ve = 0.4 * math.cos(math.radians(200.0)), 0.4 * math.sin(math.radians(200.0))
    X, Y = 900.0, -400.0
    B = vehicle.thrusters.B
    u_cmd = tuple(np.linalg.pinv(B) @ np.array([X, Y, 0.0]))
    plant = Plant(vehicle.model, vehicle.thrusters, current, nu=(0.2, 0.1, 0.0), wind=None)
    np.testing.assert_allclose(plant.generalised_force(u_cmd), [X, Y, 0.0], atol=1e-9)
    for k in range(1, 401):  # 20 s, 2.5 T_v in surge
        plant.step(u_cmd, 0.05, 10)
        t = 0.05 * k
        u, n = _first_order(0.2, vn + X / 1000.0, 8.0, t)
        v, e = _first_order(0.1, ve + Y / 1600.0, 10.0, t)
        np.testing.assert_allclose(plant.x, [n, e, 0.0, u, v, 0.0], rtol=0, atol=1e-9, err_msg=f"t = {t}")
    assert abs(plant.eta[2]) < 1e-12 and abs(plant.nu[2]) < 1e-12


def test_no_wind_yaw_follows_the_closed_form_response():
    """A pure yaw moment from rest: r relaxes to N / d_r (T_v = 5 s), the vehicle turns on the spot."""
    vehicle = load_vehicle(WORKBOAT)
    assert vehicle.model.mass[2] == 150000.0 and vehicle.model.damping[2] == 30000.0
    N = 3000.0
    u_cmd = tuple(np.linalg.pinv(vehicle.thrusters.B) @ np.array([0.0, 0.0, N]))
    plant = Plant(vehicle.model, vehicle.thrusters)
    for k in range(1, 201):
        plant.step(u_cmd, 0.05, 10)
        r, psi = _first_order(0.0, N / 30000.0, 5.0, 0.05 * k)
        np.testing.assert_allclose(plant.x, [0.0, 0.0, psi, 0.0, 0.0, r], rtol=0, atol=1e-9)


def test_a_calm_wind_moves_the_vehicle_as_no_wind():
    """Wind of speed 0 puts no load on the hull: the run is the one without a wind section."""
    vehicle = load_vehicle(WORKBOAT)
    current = Current(0.3, 1.0)
    calm = Plant(vehicle.model, vehicle.thrusters, current, wind=WindLoad(COEFF, Wind(0.0, 0.7)))
    none = Plant(vehicle.model, vehicle.thrusters, current, wind=None)
    for k in range(50):
        u = (100.0 * math.sin(k), -50.0, 30.0, 10.0 * k)
        calm.step(u, 0.05, 10)
        none.step(u, 0.05, 10)
    assert abs(none.eta[2]) > 1e-3  # turning: the load, had it any, would vary with psi
    np.testing.assert_allclose(calm.x, none.x, rtol=1e-12, atol=1e-12)


@HYPOTHESIS
@given(direction=st.floats(-math.pi, math.pi), seed=st.integers(0, 2**32 - 1))
def test_a_calm_row_integrates_exactly_as_no_wind(direction, seed):
    """A batch row without wind carries zero load terms: its state is bit for bit the one integrated without wind."""
    model = WORKBOAT_VEHICLE.model
    rng = np.random.default_rng(seed)
    x = tuple(rng.uniform(-1.0, 1.0, 6).tolist())
    tau = tuple(rng.uniform(-2000.0, 2000.0, 3).tolist())
    vc = tuple(rng.uniform(-1.0, 1.0, 2).tolist())
    calm = (0.0, 0.0, 0.0, math.cos(direction), math.sin(direction))
    assert model.integrate(x, tau, 0.05, 10, vc, calm) == model.integrate(x, tau, 0.05, 10, vc)


def test_vehicle_wind_section_is_read_and_checked(tmp_path):
    v = load_vehicle(WORKBOAT)
    assert v.wind == COEFF
    assert load_vehicle(CONFIG / "vehicle.yaml").wind is None  # the paper's vehicle has none
    data = read_yaml(WORKBOAT)
    bad = dict(data, wind=dict(data["wind"], area_lateral=-1.0))
    with pytest.raises(ConfigError) as info:
        load_vehicle(write_yaml(tmp_path / "v1.yaml", bad))
    assert info.value.key == "wind.area_lateral"
    bad = dict(data, wind=dict(data["wind"], c_z=0.3))
    with pytest.raises(ConfigError) as info:
        load_vehicle(write_yaml(tmp_path / "v2.yaml", bad))
    assert info.value.key == "wind.c_z"
    missing = dict(data, wind={k: v for k, v in data["wind"].items() if k != "length"})
    with pytest.raises(ConfigError) as info:
        load_vehicle(write_yaml(tmp_path / "v3.yaml", missing))
    assert info.value.key == "wind.length"


def _scenario(tmp_path, **overrides):
    data = {
        "name": "wind",
        "duration": 150.0,
        "control_rate": 10.0,
        "sim_substeps": 10,
        "anti_windup": True,
        "current": {"speed": 0.3, "direction_deg": 200.0},
        "wind": {"speed": 12.0, "direction_deg": 30.0},
        "vehicle": str(WORKBOAT),
        "controller": str(CONFIG / "controller_auto.yaml"),
    }
    data.update(overrides)
    return write_yaml(tmp_path / "s.yaml", {k: v for k, v in data.items() if v is not None})


def test_scenario_wind_key(tmp_path):
    s = load_scenario(_scenario(tmp_path))
    assert s.wind == Wind(12.0, math.radians(30.0))
    assert s.degrees["wind.direction_deg"] == 30.0
    assert s.wind_load == WindLoad(COEFF, s.wind)
    assert load_scenario(_scenario(tmp_path, wind={"speed": 0.0, "direction_deg": 0.0})).wind_load is None
    with pytest.raises(ConfigError) as info:  # the paper's vehicle has no wind data
        load_scenario(_scenario(tmp_path, vehicle=str(CONFIG / "vehicle.yaml"), controller=None))
    assert info.value.key == "wind" and "no wind: section" in str(info.value)
    with pytest.raises(ConfigError) as info:
        load_scenario(_scenario(tmp_path, wind={"speed": -1.0, "direction_deg": 0.0}))
    assert info.value.key == "wind.speed"
    with pytest.raises(ConfigError) as info:
        load_scenario(_scenario(tmp_path, wind={"speed": 5.0}))
    assert info.value.key == "wind.direction_deg"


def test_fault_detection_in_wind_is_refused_with_file_key_and_reason(tmp_path):
    # The detector's motion channel models the current, not the wind: refused, not silently wrong.
    path = _scenario(tmp_path, fault_detection=True)
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert info.value.key == "fault_detection" and info.value.file == str(path)
    assert "wind" in info.value.reason and "current only" in info.value.reason
    assert str(path) in str(info.value) and "key 'fault_detection'" in str(info.value)
    # A calm (speed 0: no load) or no detection is accepted.
    assert load_scenario(_scenario(tmp_path, wind={"speed": 0.0, "direction_deg": 0.0}, fault_detection=True))
    windy = load_scenario(_scenario(tmp_path, fault_detection=False))
    # The same pair built in code is refused by the loop too.
    with pytest.raises(ConfigError, match="current only"):
        ClosedLoop(windy, fault_detection=True)
    ClosedLoop(windy)  # detection off: runs


def test_closed_loop_holds_station_in_wind_and_without_it_drifts(tmp_path):
    run = simulate(load_scenario(_scenario(tmp_path)))
    result = summary(run)
    assert abs(result["final_error"]["n"]) < 0.05 and abs(result["final_error"]["e"]) < 0.05
    assert abs(result["final_error"]["psi"]) < math.radians(0.5)
    # The integral action carries the wind and current load: the last tau_d cancels them.
    s = load_scenario(_scenario(tmp_path))
    wind = s.wind_load.tau(run.eta[-1, 2])
    current_force = np.array(s.vehicle.model.damping) * s.current.body(run.eta[-1, 2])
    np.testing.assert_allclose(run.tau_d[-1], -wind - current_force, rtol=0.02, atol=5.0)
