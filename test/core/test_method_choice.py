"""The allocation method checked is the one that will run: a vehicle file's default does not veto another choice."""

from __future__ import annotations

import pytest

from dp_analysis import capability as capability_cli
from dp_core import capability as cap
from dp_core.config import load_scenario, load_vehicle, with_method
from dp_core.errors import ConfigError

from .conftest import CONFIG, CONTROLLER_AUTO_YAML, read_yaml, write_yaml

SIX = CONFIG / "vehicle_six.yaml"


@pytest.fixture
def six_without_method(tmp_path):
    """config/vehicle_six.yaml (one-way jets at thrusters[4] and [5]) with no allocation.method: scaled by default."""
    data = read_yaml(SIX)
    del data["allocation"]["method"]
    return write_yaml(tmp_path / "six.yaml", data)


def _scenario(tmp_path, vehicle, **extra):
    data = read_yaml(CONFIG / "scenarios" / "methods-six-thrusters.yaml")
    data.update(vehicle=str(vehicle), controller=str(CONTROLLER_AUTO_YAML), **extra)
    return write_yaml(tmp_path / "scenario.yaml", data)


def test_scenario_choice_runs_a_vehicle_whose_default_refuses_it(tmp_path, six_without_method):
    vehicle = load_vehicle(six_without_method)
    assert vehicle.method == "scaled" and not vehicle.method_given
    sc = load_scenario(_scenario(tmp_path, six_without_method, allocation="direct"))
    assert sc.vehicle.method == "direct"
    assert sc.vehicle.allocator().method == "direct"


def test_default_that_would_run_is_still_refused_naming_the_thruster(tmp_path, six_without_method):
    with pytest.raises(ConfigError) as exc:
        load_scenario(_scenario(tmp_path, six_without_method))
    assert exc.value.key == "thrusters[4]" and exc.value.file == str(six_without_method)
    assert "allocation.method is not given" in str(exc.value)
    with pytest.raises(ConfigError, match="allocation.method is not given"):
        load_vehicle(six_without_method).allocator()


def test_explicit_method_that_refuses_the_thrusters_is_refused_at_load(tmp_path):
    data = read_yaml(SIX)
    data["allocation"]["method"] = "scaled"
    with pytest.raises(ConfigError, match="allocation.method = scaled") as exc:
        load_vehicle(write_yaml(tmp_path / "six.yaml", data))
    assert exc.value.key == "thrusters[4]"


def test_other_choices_and_configuration_users_accept_the_defaulted_vehicle(six_without_method):
    vehicle = load_vehicle(six_without_method)
    assert with_method(vehicle, "qp").allocator().method == "qp"
    assert vehicle.configurations().configuration_for(healthy=(True,) * 6).B.shape == (3, 6)
    assert cap.check_methods(vehicle, ["direct", "qp"]) == ["direct", "qp"]
    assert cap.static_capability(vehicle, ["direct", "qp"], "wind", 90.0).cases


def test_dp_capability_methods_direct_qp_on_the_defaulted_vehicle(six_without_method, capsys):
    argv = ["--vehicle", str(six_without_method), "--methods", "direct,qp", "--step-deg", "90", "--no-progress"]
    assert capability_cli.main(argv) == 0, capsys.readouterr().err
