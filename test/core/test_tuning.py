"""Tuning rules (22)-(25), stability conditions (20), (21), (29), Appendix B and the dp-tune CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from dp_core.cli import tune_main
from dp_core.controller import ControllerGains
from dp_core.errors import TuningError
from dp_core.tuning import check_conditions, critical_gain, lure_systems, tune
from dp_core.vehicle import VehicleModel

# Table 1, read with its T_v and K_v columns swapped (NOTES §1).
T_V = (3.0384, 3.5383, 1.2564)
K_V = (0.0105, 0.0083, 0.0095)
TABLE_KP = (1718.0, 2160.0, 1894.0)
TABLE_TI = (0.6077, 0.7077, 0.2513)
TABLE_P = (0.3258, 0.2798, 0.7879)
TABLE1 = ControllerGains(TABLE_KP, TABLE_TI, TABLE_P)
DOFS = ("surge", "sway", "yaw")


@pytest.fixture
def vehicle() -> VehicleModel:
    return VehicleModel.from_time_constants(T_V, K_V)


def rel(a, b):
    return abs(a - b) / abs(b)


def test_tune_reproduces_every_cell_of_table1_within_1_percent():
    g = tune(T_V, K_V)
    for name, got, want in (("K_p", g.K_p, TABLE_KP), ("T_I", g.T_I, TABLE_TI), ("P", g.P, TABLE_P)):
        for dof, a, b in zip(DOFS, got, want):
            assert rel(a, b) < 0.01, f"{dof} {name}: tuned {a:.6g}, Table 1 {b:.6g}"


def test_tune_rules_by_hand():
    g = tune(T_V, K_V)
    # (24): K_pc = [(2/beta - 1) + sqrt((2/beta - 1)^2 - 1)] / K_v = 17.944 / K_v for beta = 0.2
    assert critical_gain(1.0, 0.2) == pytest.approx(9.0 + math.sqrt(80.0), rel=1e-15)
    assert critical_gain(1.0, 0.2) == pytest.approx(17.944, abs=1e-3)
    np.testing.assert_allclose(g.K_p, (9.0 + math.sqrt(80.0)) / np.array(K_V), rtol=1e-14)
    np.testing.assert_allclose(g.T_I, 0.2 * np.array(T_V), rtol=1e-14)  # (23)
    np.testing.assert_allclose(g.P, 0.99 / np.array(T_V), rtol=1e-14)  # (25)
    g2 = tune(T_V, K_V, beta=0.5, rho=0.5)
    np.testing.assert_allclose(g2.T_I, 0.5 * np.array(T_V), rtol=1e-14)
    np.testing.assert_allclose(g2.P, 0.5 / np.array(T_V), rtol=1e-14)
    np.testing.assert_allclose(g2.K_p, (3.0 + math.sqrt(8.0)) / np.array(K_V), rtol=1e-14)


def test_table1_as_printed_does_not_reproduce_the_gains():
    """Read as printed (T_v = 0.0105 s, K_v = 3.0384), the rules are satisfiable (no TuningError)
    but give gains nowhere near Table 1: every cell is off by far more than 1 %."""
    g = tune(K_V, T_V)  # no TuningError is raised for this reading
    for name, got, want in (("K_p", g.K_p, TABLE_KP), ("T_I", g.T_I, TABLE_TI), ("P", g.P, TABLE_P)):
        for dof, a, b in zip(DOFS, got, want):
            assert rel(a, b) > 0.01, f"{dof} {name} unexpectedly matches: {a:.6g} vs {b:.6g}"
    assert g.K_p[0] == pytest.approx(5.906, rel=1e-3)


def test_table1_gains_satisfy_the_conditions(vehicle):
    check_conditions(vehicle, TABLE1)  # must not raise
    check_conditions(vehicle, tune(T_V, K_V))


@pytest.mark.parametrize("i", range(3))
def test_TI_equal_to_Tv_violates_20(vehicle, i):
    T_I = list(TABLE_TI)
    T_I[i] = T_V[i]
    with pytest.raises(TuningError) as info:
        check_conditions(vehicle, ControllerGains(TABLE_KP, tuple(T_I), TABLE_P))
    msg = str(info.value)
    assert info.value.condition == "(20)"
    assert "(20)" in msg and DOFS[i] in msg
    assert f"{T_V[i]:.6g}" in msg  # the numbers are in the message


@pytest.mark.parametrize("i", range(3))
@pytest.mark.parametrize("factor", [1.0, 1.5, 3.0])
def test_P_at_or_above_one_over_Tv_violates_21(vehicle, i, factor):
    P = list(TABLE_P)
    P[i] = factor / T_V[i]
    with pytest.raises(TuningError) as info:
        check_conditions(vehicle, ControllerGains(TABLE_KP, TABLE_TI, tuple(P)))
    msg = str(info.value)
    assert info.value.condition == "(21)"
    assert "(21)" in msg and DOFS[i] in msg
    assert f"{P[i]:.6g}" in msg and f"{1.0 / T_V[i]:.6g}" in msg


def test_P_just_below_one_over_Tv_is_accepted(vehicle):
    P = tuple(0.999999 / t for t in T_V)
    check_conditions(vehicle, ControllerGains(TABLE_KP, TABLE_TI, P))


@pytest.mark.parametrize(
    "kwargs, condition",
    [
        (dict(beta=1.0), "(23)"),
        (dict(beta=0.0), "(23)"),
        (dict(beta=1.5), "(23)"),
        (dict(rho=1.0), "(25)"),
        (dict(rho=0.0), "(25)"),
        (dict(T_v=(0.0, 1.0, 1.0)), "(22)"),
        (dict(K_v=(0.01, -0.01, 0.01)), "(22)"),
        (dict(T_v=(1.0, 1.0)), "(22)"),
    ],
)
def test_tune_refuses_bad_parameters(kwargs, condition):
    T_v = kwargs.pop("T_v", T_V)
    K_v = kwargs.pop("K_v", K_V)
    with pytest.raises(TuningError) as info:
        tune(T_v, K_v, **kwargs)
    assert info.value.condition == condition
    assert condition in str(info.value)


OMEGA = np.logspace(-4, 4, 20_001)


@pytest.mark.parametrize("gains", [TABLE1, tune(T_V, K_V)], ids=["table1", "tuned"])
def test_appendix_b_G_T_is_positive_real_for_table1_gains(vehicle, gains):
    systems = lure_systems(vehicle, gains)
    assert set(systems) == set(DOFS)
    for dof, sys in systems.items():
        G = sys.G_T(OMEGA)
        assert G.shape == OMEGA.shape
        assert np.all(G.real >= 0.0), f"{dof}: min Re G_T = {G.real.min():.3g}"


def test_appendix_b_G_T_matches_closed_form(vehicle):
    """G_T(s) = 1 + (K_p/m)/(s + d/m) + K_p P / (m s (s + d/m)) - (1/T_I)/(s + 1/T_I) from (27)/(28)."""
    systems = lure_systems(vehicle, TABLE1)
    s = 1j * OMEGA
    for i, dof in enumerate(DOFS):
        m, d = vehicle.mass[i], vehicle.damping[i]
        K_p, T_I, P = TABLE_KP[i], TABLE_TI[i], TABLE_P[i]
        want = 1 + (K_p / m) / (s + d / m) + K_p * P / (m * s * (s + d / m)) - (1 / T_I) / (s + 1 / T_I)
        np.testing.assert_allclose(systems[dof].G_T(OMEGA), want, rtol=1e-9)


def test_appendix_b_violating_21_gives_negative_real_part(vehicle):
    """Checked numerically: with P = 3/T_v, Re G_T(j omega) < 0 at low frequency for every DOF.
    (Re G_T = K_p (d/m - P) / (m ((d/m)^2 + omega^2)) + T_I^2 omega^2 / (1 + T_I^2 omega^2).)"""
    bad = ControllerGains(TABLE_KP, TABLE_TI, tuple(3.0 / t for t in T_V))
    for dof, sys in lure_systems(vehicle, bad).items():
        re = sys.G_T(OMEGA).real
        assert re.min() < 0.0, dof
        assert re[0] < -30.0  # about -2 K_p K_v = -36 at omega -> 0
    with pytest.raises(TuningError):
        check_conditions(vehicle, bad)


@pytest.mark.parametrize("i", range(3))
def test_dp_tune_json(capsys, i):
    code = tune_main(["--Tv", str(T_V[i]), "--Kv", str(K_V[i]), "--json"])
    assert code == 0
    out, err = capsys.readouterr()
    lines = out.strip().splitlines()
    assert len(lines) == 1
    data = json.loads(lines[0])
    assert set(data) == {"Kp", "TI", "P"}
    assert rel(data["Kp"], TABLE_KP[i]) < 0.01
    assert rel(data["TI"], TABLE_TI[i]) < 0.01
    assert rel(data["P"], TABLE_P[i]) < 0.01


def test_dp_tune_surge_json_exact_command(capsys):
    assert tune_main(["--Tv", "3.0384", "--Kv", "0.0105", "--json"]) == 0
    out = capsys.readouterr().out
    data = json.loads(out)  # exactly one JSON document on stdout
    assert data == pytest.approx({"Kp": 1718.0, "TI": 0.6077, "P": 0.3258}, rel=0.01)


def test_dp_tune_text_output(capsys):
    assert tune_main(["--Tv", "3.0384", "--Kv", "0.0105"]) == 0
    out = capsys.readouterr().out
    assert "K_p" in out and "1708.98" in out


@pytest.mark.parametrize(
    "extra, condition",
    [(["--beta", "1.5"], "(23)"), (["--beta=0"], "(23)"), (["--beta=-0.2"], "(23)"), (["--rho", "1.2"], "(25)")],
)
def test_dp_tune_bad_parameter_exits_2_naming_the_condition(capsys, extra, condition):
    code = tune_main(["--Tv", "3.0384", "--Kv", "0.0105", "--json", *extra])
    assert code == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert condition in err


def test_dp_tune_bad_Tv_exits_2(capsys):
    assert tune_main(["--Tv=-1", "--Kv", "0.0105"]) == 2
    assert "(22)" in capsys.readouterr().err
