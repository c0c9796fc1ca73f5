"""Lock-step runs through five separate node processes reproduce the reference simulation exactly."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from dp_core.config import load_scenario
from dp_core.metrics import summary
from dp_core.simulation import simulate
from dp_sim.analysis import load_run, read_messages

from .helpers import dp_run, write_scenario

COMBINED = dict(
    duration=30.0,
    setpoints=[
        {"t": 0.0, "n": 0.0, "e": 0.0, "psi_deg": 0.0},
        {"t": 4.0, "n": 6.0, "e": -4.0, "psi_deg": 60.0},
    ],
    faults=[
        {"t": 8.0, "thruster": "bow_starboard", "accommodate": False},              # physical only
        {"t": 12.0, "thruster": "bow_starboard", "accommodate": False, "failed": False},  # repaired
        {"t": 15.0, "thruster": "stern_port", "accommodate": True},                # failed and accommodated
    ],
)


@pytest.mark.parametrize("anti_windup", [True, False], ids=["aw", "no-aw"])
def test_graph_matches_reference_to_1e9(tmp_path, procs, domain_id, anti_windup):
    scenario_file = write_scenario(tmp_path / f"combined-{anti_windup}.yaml", anti_windup=anti_windup, **COMBINED)
    scenario = load_scenario(scenario_file)
    reference = simulate(scenario)
    out = tmp_path / "run"
    run = dp_run(procs, scenario_file, out, domain_id)
    stdout, stderr = run.communicate(timeout=240)
    assert run.returncode == 0, stderr

    messages, counts = read_messages(out / "bag", {"/dp/sim/odom", "/dp/thruster_cmd"})
    odom = messages["/dp/sim/odom"]
    N = scenario.steps
    assert len(odom) == N + 1 == counts["/dp/sim/odom"]
    steps = [round((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) * scenario.control_rate) for m in odom]
    assert steps == list(range(N + 1)), "a step was lost, repeated or reordered"

    graph = load_run(out / "bag")
    assert graph.eta.shape == reference.eta.shape
    assert np.max(np.abs(graph.eta[:, :2] - reference.eta[:, :2])) < 1e-9
    dpsi = np.angle(np.exp(1j * (graph.eta[:, 2] - reference.eta[:, 2])))
    assert np.max(np.abs(dpsi)) < 1e-9
    assert np.max(np.abs(graph.nu - reference.nu)) < 1e-9
    # The commands, the scaling and the accommodation match step by step too.
    assert np.max(np.abs(graph.u_cmd - reference.u_cmd)) < 1e-9
    assert np.max(np.abs(graph.alpha - reference.alpha)) < 1e-9
    assert np.array_equal(graph.healthy, reference.healthy)
    assert np.array_equal(graph.u_applied == 0.0, reference.u_applied == 0.0)

    written = json.loads((out / "summary.json").read_text())
    expected = summary(reference)
    assert written["steps"] == N and written["scenario"] == scenario.name
    for key in ("iae", "final_error", "max_overshoot"):
        for axis in ("n", "e", "psi"):
            assert math.isclose(written[key][axis], expected[key][axis], rel_tol=1e-7, abs_tol=1e-9), (key, axis)
    assert written["thrust_limit_violations"] == expected["thrust_limit_violations"]
    assert written["messages"]["/dp/sim/odom"] == N + 1
    assert written["messages"]["/dp/allocation"] == N
    # Accommodated from t = 15 s: stern_port is commanded exactly 0 N from then on.
    k15 = scenario.step_of(15.0)
    assert np.all(graph.u_cmd[k15:, 2] == 0.0)
    # Physically failed between 8 s and 12 s: bow_starboard applied 0 N though commanded.
    k8, k12 = scenario.step_of(8.0), scenario.step_of(12.0)
    assert np.all(graph.u_applied[k8:k12, 1] == 0.0) and np.any(graph.u_cmd[k8:k12, 1] != 0.0)


WORKBOAT = dict(
    duration=30.0,
    current={"speed": 0.4, "direction_deg": 200.0},
    wind={"speed": 14.0, "direction_deg": 30.0},
    setpoints=[
        {"t": 0.0, "n": 0.0, "e": 0.0, "psi_deg": 0.0},
        {"t": 5.0, "n": 3.0, "e": 2.0, "psi_deg": -40.0},
    ],
    faults=[{"t": 12.0, "thruster": "stern_port", "accommodate": True}],
)


def test_graph_matches_reference_to_1e9_in_wind(tmp_path, procs, domain_id):
    """A surface vehicle in wind and current: the wind load turns with the heading inside every RK4 stage."""
    from .helpers import REPO

    scenario_file = write_scenario(
        tmp_path / "workboat-wind.yaml", **WORKBOAT,
        vehicle=str(REPO / "test" / "data" / "vehicles" / "workboat.yaml"),
        controller=str(REPO / "config" / "controller_auto.yaml"),
    )
    scenario = load_scenario(scenario_file)
    assert scenario.wind_load is not None
    reference = simulate(scenario)
    out = tmp_path / "run"
    run = dp_run(procs, scenario_file, out, domain_id)
    _, stderr = run.communicate(timeout=240)
    assert run.returncode == 0, stderr
    params = (out / "params.yaml").read_text()
    assert "wind:" in params and "direction_deg: 30.0" in params

    graph = load_run(out / "bag")
    assert graph.eta.shape == reference.eta.shape
    assert np.max(np.abs(graph.eta[:, :2] - reference.eta[:, :2])) < 1e-9
    dpsi = np.angle(np.exp(1j * (graph.eta[:, 2] - reference.eta[:, 2])))
    assert np.max(np.abs(dpsi)) < 1e-9
    assert np.max(np.abs(graph.nu - reference.nu)) < 1e-9
    assert np.max(np.abs(graph.u_cmd - reference.u_cmd)) < 1e-9
    # The wind acted: the same run without it ends elsewhere.
    calm = simulate(load_scenario(write_scenario(
        tmp_path / "workboat-calm.yaml", **{**WORKBOAT, "wind": {"speed": 0.0, "direction_deg": 30.0}},
        vehicle=str(REPO / "test" / "data" / "vehicles" / "workboat.yaml"),
        controller=str(REPO / "config" / "controller_auto.yaml"),
    )))
    assert np.max(np.abs(calm.eta[:, :2] - graph.eta[:, :2])) > 0.05
