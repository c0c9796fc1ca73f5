"""dp-identify on a coupled vessel: the per-DOF fit, against the diagonal approximation, and what coupling costs it.

In process (the reference simulation of the identification manoeuvre); the
graph path of dp-identify is tested in test/graph/test_identify.py.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from dp_analysis.identify import Signals, fit_signals, format_result, identification_scenario, result_dict
from dp_core.config import load_scenario, load_vehicle
from dp_core.simulation import simulate

PAPER = Path(__file__).resolve().parents[1] / "config" / "vehicle.yaml"


def coupled_paper_vehicle(tmp_path: Path, coupling: float) -> Path:
    """The paper's vehicle as dp_3dof, with sway-yaw terms ``coupling sqrt(M22 M33)`` and likewise in D."""
    data = yaml.safe_load(PAPER.read_text())
    model = load_vehicle(PAPER).model
    M, D = np.diag(model.mass), np.diag(model.damping)
    M[1, 2] = M[2, 1] = coupling * math.sqrt(M[1, 1] * M[2, 2])
    D[1, 2] = D[2, 1] = coupling * math.sqrt(D[1, 1] * D[2, 2])
    data["model"] = {"kind": "dp_3dof", "M": M.tolist(), "D": D.tolist()}
    path = tmp_path / f"coupled-{coupling}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def identified(tmp_path: Path, coupling: float) -> dict:
    vehicle_file = coupled_paper_vehicle(tmp_path, coupling)
    vehicle = load_vehicle(vehicle_file)
    data, _ = identification_scenario(vehicle_file, vehicle, "identify")
    (tmp_path / "identify.yaml").write_text(yaml.safe_dump(data))
    scenario = load_scenario(tmp_path / "identify.yaml")
    run = simulate(scenario)
    tau = run.u_applied @ vehicle.thrusters.B.T
    signals = Signals(run.t, run.nu, run.eta[:, 2], tau, scenario.dt, "/dp/sim/odom", {})
    truth = (vehicle.model.T_v, vehicle.model.K_v)
    return result_dict(fit_signals(signals), signals, {"vehicle": str(vehicle_file)}, truth, vehicle.model.kind)


def test_an_uncoupled_dp_3dof_vessel_is_fitted_exactly(tmp_path):
    result = identified(tmp_path, 0.0)
    model = load_vehicle(PAPER).model
    np.testing.assert_allclose(result["T_v"], model.T_v, rtol=1e-6)
    np.testing.assert_allclose(result["K_v"], model.K_v, rtol=1e-6)
    assert result["coupling"]["model_kind"] == "dp_3dof"
    assert max(result["coupling"]["unexplained"]) < 1e-9


def test_the_report_says_what_the_coupling_costs_the_fit(tmp_path):
    result = identified(tmp_path, 0.3)
    unexplained = dict(zip(("surge", "sway", "yaw"), result["coupling"]["unexplained"]))
    # Surge is not coupled: still exact. Sway and yaw are: the per-DOF model leaves variance unexplained,
    # yaw most (the sway force's moment arm), and the fitted T_v move off the diagonal approximation.
    assert unexplained["surge"] < 1e-9
    assert unexplained["sway"] > 1e-4 and unexplained["yaw"] > 0.5
    assert abs(result["error_pct"]["T_v"][0]) < 1e-4 and abs(result["error_pct"]["T_v"][1]) > 0.1
    text = format_result(result)
    assert "coupled vessel (dp_3dof)" in text and "M_ii / D_ii" in text
    assert f"yaw {unexplained['yaw']:.3g}" in text


def test_a_first_order_vessel_has_no_coupling_entry(tmp_path):
    vehicle = load_vehicle(PAPER)
    data, _ = identification_scenario(PAPER, vehicle, "identify")
    (tmp_path / "identify.yaml").write_text(yaml.safe_dump(data))
    scenario = load_scenario(tmp_path / "identify.yaml")
    run = simulate(scenario)
    signals = Signals(run.t, run.nu, run.eta[:, 2], run.u_applied @ vehicle.thrusters.B.T, scenario.dt, "odom", {})
    result = result_dict(fit_signals(signals), signals, {}, (vehicle.model.T_v, vehicle.model.K_v))
    assert "coupling" not in result and "coupled" not in format_result(result)
    assert result["error_pct"]["T_v"] == pytest.approx([0.0, 0.0, 0.0], abs=1e-4)
