"""Configuration files: defaults, auto-tuning and every kind of bad input, each naming file and key."""

from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path

import pytest

from dp_core.config import Fault, load_controller, load_scenario, load_vehicle
from dp_core.errors import ConfigError

from .conftest import (
    CONFIG,
    CONTROLLER_AUTO_YAML,
    CONTROLLER_YAML,
    PAPER_1,
    PAPER_3,
    SCENARIOS,
    VEHICLE_YAML,
    read_yaml,
    write_yaml,
)

NAMES = ("bow_port", "bow_starboard", "stern_port", "stern_starboard")
NOTES_MASS = (289.4, 426.3, 132.3)
NOTES_DAMPING = (95.24, 120.5, 105.3)


# --- defaults -----------------------------------------------------------------------------------


def test_default_controller_is_table1_exactly():
    c = load_controller()
    assert c.gains.K_p == (1718.0, 2160.0, 1894.0)
    assert c.gains.T_I == (0.6077, 0.7077, 0.2513)
    assert c.gains.P == (0.3258, 0.2798, 0.7879)
    assert c.auto is False
    assert load_controller(CONTROLLER_YAML, load_vehicle()).gains == c.gains


def test_default_vehicle_masses_follow_notes():
    v = load_vehicle()
    for got, want in zip(v.model.mass, NOTES_MASS):
        assert got == pytest.approx(want, rel=1e-3)
    for got, want in zip(v.model.damping, NOTES_DAMPING):
        assert got == pytest.approx(want, rel=1e-3)
    assert v.thrusters.names == NAMES
    assert v.weights == (1.0, 1.0, 1.0, 1.0)
    assert Path(v.source) == VEHICLE_YAML


def test_float_with_exponent_loads_as_float():
    v = load_vehicle(VEHICLE_YAML)  # max_condition: 1.0e4
    assert isinstance(v.max_condition, float)
    assert v.max_condition == 1.0e4


def test_exponent_float_in_scenario(tmp_path):
    text = PAPER_1.read_text().replace("duration: 200.0", "duration: 2.0e2")
    text = text.replace("../vehicle.yaml", str(VEHICLE_YAML)).replace("../controller.yaml", str(CONTROLLER_YAML))
    assert "2.0e2" in text
    path = tmp_path / "exp.yaml"
    path.write_text(text)
    s = load_scenario(path)
    assert s.duration == 200.0 and s.steps == 4000


def test_auto_controller_gives_tuned_gains():
    v = load_vehicle()
    c = load_controller(CONTROLLER_AUTO_YAML, v)
    assert c.auto is True
    for got, want in zip(c.gains.K_p, (1718.0, 2160.0, 1894.0)):
        assert got == pytest.approx(want, rel=0.01)
    for got, want in zip(c.gains.T_I, (0.6077, 0.7077, 0.2513)):
        assert got == pytest.approx(want, rel=0.01)
    for got, want in zip(c.gains.P, (0.3258, 0.2798, 0.7879)):
        assert got == pytest.approx(want, rel=0.01)
    assert c.gains.K_p[0] == pytest.approx((9 + math.sqrt(80)) / 0.0105, rel=1e-12)


def test_auto_controller_needs_the_vehicle():
    with pytest.raises(ConfigError) as info:
        load_controller(CONTROLLER_AUTO_YAML)
    assert str(CONTROLLER_AUTO_YAML) in str(info.value) and "auto" in str(info.value)


def test_paper_scenarios_load():
    for path in sorted(SCENARIOS.glob("paper-*.yaml")):
        s = load_scenario(path)
        assert s.steps == 4000 and s.dt == 0.05
        assert s.current.speed == 0.5 and s.current.direction == pytest.approx(math.radians(20.0))
        assert [sp.t for sp in s.setpoints] == [0.0, 20.0]
        assert s.setpoints[1].eta == pytest.approx((20.0, 20.0, math.pi / 2))
    s3 = load_scenario(PAPER_3)
    assert s3.faults == (Fault(0.0, "stern_port", 2, True, True),)


def test_scenario_steps_and_step_of(paper1):
    s = paper1
    assert s.control_rate == 20.0 and s.duration == 200.0
    assert s.steps == 4000
    assert s.step_of(0.0) == 0
    assert s.step_of(20.0) == 400
    assert s.step_of(20.01) == 401
    assert s.step_of(19.999) == 400
    assert s.step_of(0.15) == 3  # 0.15 * 20 = 3.0000000000000004 in floats
    assert s.step_of(-1.0) == 0
    assert s.setpoint_schedule() == [(0, (0.0, 0.0, 0.0)), (400, s.setpoints[1].eta)]


def test_relative_paths_resolve_against_the_scenario_file(tmp_path, monkeypatch, vehicle_data, scenario_data):
    vehicle_data["model"]["surge"] = {"mass": 250.0, "damping": 100.0}  # T_v = 2.5 s, Table 1 gains still valid
    write_yaml(tmp_path / "models" / "heavy.yaml", vehicle_data)
    write_yaml(tmp_path / "models" / "ctrl.yaml", read_yaml(CONTROLLER_YAML))
    scenario_data["vehicle"] = "../models/heavy.yaml"
    scenario_data["controller"] = "../models/ctrl.yaml"
    path = write_yaml(tmp_path / "scenarios" / "s.yaml", scenario_data)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    s = load_scenario(path)
    assert s.vehicle.model.mass[0] == 250.0 and s.vehicle.model.damping[0] == 100.0
    assert Path(s.vehicle.source).resolve() == (tmp_path / "models" / "heavy.yaml").resolve()
    # a relative path that does not exist next to the scenario is an error naming the key
    scenario_data["vehicle"] = "heavy.yaml"
    bad = write_yaml(tmp_path / "scenarios" / "bad.yaml", scenario_data)
    with pytest.raises(ConfigError) as info:
        load_scenario(bad)
    assert str(bad) in str(info.value) and "key 'vehicle'" in str(info.value)


def test_scenario_without_vehicle_uses_defaults(tmp_path, scenario_data):
    del scenario_data["vehicle"]
    del scenario_data["controller"]
    s = load_scenario(write_yaml(tmp_path / "s.yaml", scenario_data))
    assert Path(s.vehicle.source) == VEHICLE_YAML
    assert s.controller.gains.K_p == (1718.0, 2160.0, 1894.0)


# --- bad inputs ---------------------------------------------------------------------------------


def expect_error(load, path, key, *words):
    with pytest.raises(ConfigError) as info:
        load(path)
    msg = str(info.value)
    assert str(path) in msg, msg
    assert f"key '{key}'" in msg, msg
    assert info.value.key == key
    assert Path(info.value.file) == Path(path)
    for w in words:
        assert w in msg, msg
    return msg


def test_unknown_top_level_key_in_vehicle(tmp_path, vehicle_data):
    vehicle_data["colour"] = "yellow"
    path = write_yaml(tmp_path / "v.yaml", vehicle_data)
    expect_error(load_vehicle, path, "colour", "unknown key")


def test_unknown_nested_key_in_vehicle(tmp_path, vehicle_data):
    vehicle_data["model"]["sway"]["T_V"] = 3.5
    path = write_yaml(tmp_path / "v.yaml", vehicle_data)
    expect_error(load_vehicle, path, "model.sway.T_V", "unknown key")


def test_unknown_key_in_thruster(tmp_path, vehicle_data):
    vehicle_data["thrusters"][1]["diameter"] = 0.1
    path = write_yaml(tmp_path / "v.yaml", vehicle_data)
    expect_error(load_vehicle, path, "thrusters[1].diameter", "unknown key")


def test_unknown_key_in_controller(tmp_path, controller_data):
    controller_data["gains"]["yaw"]["K_d"] = 1.0
    path = write_yaml(tmp_path / "c.yaml", controller_data)
    expect_error(load_controller, path, "gains.yaw.K_d", "unknown key")
    controller_data["gains"]["yaw"].pop("K_d")
    controller_data["typo"] = 1
    path = write_yaml(tmp_path / "c2.yaml", controller_data)
    expect_error(load_controller, path, "typo", "unknown key")


def test_unknown_key_in_scenario(tmp_path, scenario_data):
    scenario_data["current"]["depth"] = 3.0
    path = write_yaml(tmp_path / "s.yaml", scenario_data)
    expect_error(load_scenario, path, "current.depth", "unknown key")
    del scenario_data["current"]["depth"]
    scenario_data["setpoints"][1]["psi"] = 90.0
    path = write_yaml(tmp_path / "s2.yaml", scenario_data)
    expect_error(load_scenario, path, "setpoints[1].psi", "unknown key")
    del scenario_data["setpoints"][1]["psi"]
    scenario_data["anti_windows"] = True
    path = write_yaml(tmp_path / "s3.yaml", scenario_data)
    expect_error(load_scenario, path, "anti_windows", "unknown key")


def test_missing_required_key_in_controller(tmp_path, controller_data):
    del controller_data["gains"]["sway"]["P"]
    expect_error(load_controller, write_yaml(tmp_path / "c.yaml", controller_data), "gains.sway.P", "missing")


def test_missing_required_key_in_vehicle_model(tmp_path, vehicle_data):
    del vehicle_data["model"]["yaw"]["K_v"]
    expect_error(load_vehicle, write_yaml(tmp_path / "v.yaml", vehicle_data), "model.yaw.K_v", "missing")


def test_missing_required_key_in_scenario(tmp_path, scenario_data):
    del scenario_data["duration"]
    expect_error(load_scenario, write_yaml(tmp_path / "s.yaml", scenario_data), "duration", "missing")


@pytest.mark.parametrize("field", ["name", "direction_deg", "upper"])
def test_missing_required_key_in_thruster(tmp_path, vehicle_data, field):
    del vehicle_data["thrusters"][2][field]
    expect_error(load_vehicle, write_yaml(tmp_path / "v.yaml", vehicle_data), f"thrusters[2].{field}", "missing")


@pytest.mark.parametrize("field", ["x"])
def test_non_numeric_thruster_value_names_the_key(tmp_path, vehicle_data, field):
    vehicle_data["thrusters"][0][field] = "abc"
    expect_error(load_vehicle, write_yaml(tmp_path / "v.yaml", vehicle_data), f"thrusters[0].{field}", "number")


def test_zero_time_constant(tmp_path, vehicle_data):
    vehicle_data["model"]["surge"]["T_v"] = 0
    expect_error(load_vehicle, write_yaml(tmp_path / "v.yaml", vehicle_data), "model.surge.T_v", "> 0")


def test_negative_mass(tmp_path, vehicle_data):
    vehicle_data["model"]["sway"] = {"mass": -1, "damping": 120.5}
    expect_error(load_vehicle, write_yaml(tmp_path / "v.yaml", vehicle_data), "model.sway.mass", "> 0", "-1")


def test_both_or_neither_model_forms(tmp_path, vehicle_data):
    vehicle_data["model"]["yaw"]["mass"] = 132.3
    expect_error(load_vehicle, write_yaml(tmp_path / "v.yaml", vehicle_data), "model.yaw")


def test_non_positive_controller_gain(tmp_path, controller_data):
    controller_data["gains"]["surge"]["T_I"] = 0.0
    expect_error(load_controller, write_yaml(tmp_path / "c.yaml", controller_data), "gains.surge.T_I", "> 0")


def test_lower_not_below_upper(tmp_path, vehicle_data):
    vehicle_data["thrusters"][0]["lower"] = 200.0
    msg = expect_error(load_vehicle, write_yaml(tmp_path / "v.yaml", vehicle_data), "thrusters[0]")
    assert "200" in msg and "150" in msg


def test_lower_not_negative(tmp_path, vehicle_data):
    vehicle_data["thrusters"][3]["lower"] = 0.0
    expect_error(load_vehicle, write_yaml(tmp_path / "v.yaml", vehicle_data), "thrusters[3]", "L < 0 < U")


def test_duplicate_thruster_names_in_file(tmp_path, vehicle_data):
    vehicle_data["thrusters"][1]["name"] = "bow_port"
    expect_error(load_vehicle, write_yaml(tmp_path / "v.yaml", vehicle_data), "thrusters", "duplicate")


def test_underactuated_vehicle_file(tmp_path, vehicle_data):
    for t in vehicle_data["thrusters"]:
        t["direction_deg"] = 0.0  # all push forward: no sway at all
    expect_error(load_vehicle, write_yaml(tmp_path / "v.yaml", vehicle_data), "thrusters", "rank")


def test_bad_weights(tmp_path, vehicle_data):
    vehicle_data["allocation"]["weights"] = [1.0, 1.0, 1.0]
    expect_error(load_vehicle, write_yaml(tmp_path / "v.yaml", vehicle_data), "allocation.weights")
    vehicle_data["allocation"]["weights"] = [1.0, 1.0, 0.0, 1.0]
    expect_error(load_vehicle, write_yaml(tmp_path / "v2.yaml", vehicle_data), "allocation.weights")


def test_fault_naming_unknown_thruster(tmp_path, scenario_data):
    scenario_data["faults"] = [{"t": 10.0, "thruster": "stern_prot", "accommodate": True}]
    path = write_yaml(tmp_path / "s.yaml", scenario_data)
    msg = expect_error(load_scenario, path, "faults[0].thruster", "stern_prot")
    for name in NAMES:
        assert name in msg


def test_fault_by_index(tmp_path, scenario_data):
    scenario_data["faults"] = [{"t": 10.0, "thruster": 2, "accommodate": True}]
    s = load_scenario(write_yaml(tmp_path / "s.yaml", scenario_data))
    assert s.faults == (Fault(10.0, "stern_port", 2, True, True),)
    assert s.fault_schedule() == [(200, s.faults[0])]


def test_two_accommodated_faults_leave_the_vehicle_underactuated(tmp_path, scenario_data):
    scenario_data["faults"] = [
        {"t": 10.0, "thruster": "stern_port", "accommodate": True},
        {"t": 30.0, "thruster": "bow_port", "accommodate": True},
    ]
    path = write_yaml(tmp_path / "s.yaml", scenario_data)
    msg = expect_error(load_scenario, path, "faults[1].thruster", "under-actuated")
    assert "rank" in msg


def test_fault_then_repair_then_fault_is_accepted(tmp_path, scenario_data):
    scenario_data["faults"] = [
        {"t": 10.0, "thruster": "stern_port", "accommodate": True},
        {"t": 20.0, "thruster": "stern_port", "accommodate": True, "failed": False},
        {"t": 30.0, "thruster": "bow_port", "accommodate": True},
    ]
    s = load_scenario(write_yaml(tmp_path / "s.yaml", scenario_data))
    assert [f.t for f in s.faults] == [10.0, 20.0, 30.0]


def test_duration_times_rate_not_integral(tmp_path, scenario_data):
    scenario_data["duration"] = 200.01
    path = write_yaml(tmp_path / "s.yaml", scenario_data)
    expect_error(load_scenario, path, "duration", "whole number")


def test_setpoint_times_must_increase(tmp_path, scenario_data):
    scenario_data["setpoints"][1]["t"] = 0.0
    expect_error(load_scenario, write_yaml(tmp_path / "s.yaml", scenario_data), "setpoints[1].t", "increase")
    scenario_data["setpoints"][1]["t"] = -5.0
    expect_error(load_scenario, write_yaml(tmp_path / "s2.yaml", scenario_data), "setpoints[1].t")


def test_setpoint_after_end(tmp_path, scenario_data):
    scenario_data["setpoints"][1]["t"] = 250.0
    expect_error(load_scenario, write_yaml(tmp_path / "s.yaml", scenario_data), "setpoints[1].t", "after the end")


def test_wrong_types(tmp_path, scenario_data):
    data = copy.deepcopy(scenario_data)
    data["control_rate"] = "fast"
    expect_error(load_scenario, write_yaml(tmp_path / "s.yaml", data), "control_rate", "number")
    data = copy.deepcopy(scenario_data)
    data["anti_windup"] = "yes please"
    expect_error(load_scenario, write_yaml(tmp_path / "s2.yaml", data), "anti_windup")
    data = copy.deepcopy(scenario_data)
    data["sim_substeps"] = 2.5
    expect_error(load_scenario, write_yaml(tmp_path / "s3.yaml", data), "sim_substeps", "integer")


def test_negative_current_speed(tmp_path, scenario_data):
    scenario_data["current"]["speed"] = -0.5
    expect_error(load_scenario, write_yaml(tmp_path / "s.yaml", scenario_data), "current.speed")


def test_errors_in_the_vehicle_file_name_the_vehicle_file(tmp_path, vehicle_data, scenario_data):
    vehicle_data["model"]["surge"]["T_v"] = 0
    vpath = write_yaml(tmp_path / "v.yaml", vehicle_data)
    scenario_data["vehicle"] = "v.yaml"
    spath = write_yaml(tmp_path / "s.yaml", scenario_data)
    with pytest.raises(ConfigError) as info:
        load_scenario(spath)
    assert str(vpath.resolve()) in str(info.value)
    assert "model.surge.T_v" in str(info.value)


def test_unstable_gains_refused_when_checked(tmp_path, controller_data):
    controller_data["gains"]["surge"]["P"] = 1.0  # > 1/T_v = 0.329
    path = write_yaml(tmp_path / "c.yaml", controller_data)
    with pytest.raises(ConfigError) as info:
        load_controller(path, load_vehicle())
    assert str(path) in str(info.value) and "(21)" in str(info.value) and "gains" in str(info.value)
    controller_data["check_stability"] = False
    path = write_yaml(tmp_path / "c2.yaml", controller_data)
    assert load_controller(path, load_vehicle()).gains.P[0] == 1.0


def test_missing_and_invalid_files(tmp_path):
    missing = tmp_path / "nope.yaml"
    with pytest.raises(ConfigError) as info:
        load_vehicle(missing)
    assert str(missing) in str(info.value)
    broken = tmp_path / "broken.yaml"
    broken.write_text("model: [unclosed\n")
    with pytest.raises(ConfigError) as info:
        load_vehicle(broken)
    assert str(broken) in str(info.value)


def test_config_objects_are_frozen(paper1):
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper1.duration = 10.0


# ---------------------------------------------------------------- allocation strategies


def test_unknown_allocation_method(tmp_path, vehicle_data):
    vehicle_data["allocation"]["method"] = "pseudo"
    expect_error(
        load_vehicle,
        write_yaml(tmp_path / "v.yaml", vehicle_data),
        "allocation.method",
        "unknown allocation method 'pseudo'",
        "scaled, clipped, qp, direct",
    )


def test_scaled_refuses_a_one_way_thruster_by_name(tmp_path, vehicle_data):
    vehicle_data["thrusters"][1]["lower"] = 0.0
    msg = expect_error(
        load_vehicle,
        write_yaml(tmp_path / "v.yaml", vehicle_data),
        "thrusters[1]",
        "bow_starboard",
        "L = 0 N",
        "U = 150 N",
        "origin",
    )
    assert "allocation.method = scaled" in msg
    # the same thruster is fine for the methods that accept one-way limits
    for method in ("clipped", "qp", "direct"):
        vehicle_data["allocation"]["method"] = method
        assert load_vehicle(write_yaml(tmp_path / f"{method}.yaml", vehicle_data)).method == method


def test_non_positive_qp_weights_and_epsilon(tmp_path, vehicle_data):
    vehicle_data["allocation"]["qp"] = {"Q": [1.0, 0.0, 1.0], "epsilon": 1e-6}
    expect_error(load_vehicle, write_yaml(tmp_path / "v.yaml", vehicle_data), "allocation.qp.Q", "> 0")
    vehicle_data["allocation"]["qp"] = {"Q": [1.0, 1.0, 1.0], "epsilon": -1.0}
    expect_error(load_vehicle, write_yaml(tmp_path / "v2.yaml", vehicle_data), "allocation.qp.epsilon", "> 0")
    vehicle_data["allocation"]["qp"] = {"Q": [1.0, 1.0, 1.0], "rho": 2.0}
    expect_error(load_vehicle, write_yaml(tmp_path / "v3.yaml", vehicle_data), "allocation.qp.rho", "unknown key")


def test_negative_allocation_weight(tmp_path, vehicle_data):
    vehicle_data["allocation"]["weights"] = [1.0, -2.0, 1.0, 1.0]
    expect_error(load_vehicle, write_yaml(tmp_path / "v.yaml", vehicle_data), "allocation.weights", "> 0")


def test_scenario_allocation_override(tmp_path, scenario_data):
    scenario_data["allocation"] = "direct"
    scenario = load_scenario(write_yaml(tmp_path / "s.yaml", scenario_data))
    assert scenario.vehicle.method == "direct" and scenario.vehicle.allocator().method == "direct"
    scenario_data["allocation"] = "lp"
    expect_error(
        load_scenario, write_yaml(tmp_path / "s2.yaml", scenario_data), "allocation", "unknown allocation method"
    )
    # scaled on a vehicle with one-way jets: the scenario file and the thruster are named
    scenario_data["allocation"] = "scaled"
    scenario_data["vehicle"] = str(CONFIG / "vehicle_six.yaml")
    scenario_data["controller"] = str(CONFIG / "controller_auto.yaml")
    with pytest.raises(ConfigError) as info:
        load_scenario(write_yaml(tmp_path / "s3.yaml", scenario_data))
    assert "s3.yaml" in str(info.value) and "jet_port" in str(info.value)


def test_six_thruster_vehicle_loads_for_every_method_but_scaled():
    vehicle = load_vehicle(CONFIG / "vehicle_six.yaml")
    assert len(vehicle.thrusters) == 6 and vehicle.method == "direct"
    assert any(t.lower == 0.0 for t in vehicle.thrusters.thrusters)
    assert any(t.lower < 0.0 and -t.lower != t.upper for t in vehicle.thrusters.thrusters)
