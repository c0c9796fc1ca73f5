"""The one step rule (dp_core.timing) shared by the scenario, the runner and the nodes; drawing geometry."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from dp_core.geometry import body_to_world, hull_outline, thrust_arrows
from dp_core.thrusters import x_configuration
from dp_core.timing import step_at, step_of_ns, step_time_ns

rates = st.sampled_from([1.0, 3.0, 7.0, 10.0, 20.0, 50.0, 100.0, 1000.0, 0.1, 33.3])


@given(k=st.integers(0, 10_000_000), rate=rates)
def test_stamp_maps_back_to_its_step(k, rate):
    assert step_of_ns(step_time_ns(k, rate), rate) == k


@given(k=st.integers(1, 1_000_000), rate=rates, frac=st.floats(0.001, 0.999))
def test_a_time_belongs_to_the_first_step_at_or_after_it(k, rate, frac):
    t = (k - 1 + frac) / rate
    assert step_at(t, rate) == k
    assert step_at(k / rate, rate) == k


def test_scenario_uses_the_same_rule(tmp_path):
    from dp_core.config import load_scenario

    path = tmp_path / "s.yaml"
    path.write_text(
        "name: s\nduration: 10.0\ncontrol_rate: 3.0\nsim_substeps: 1\nanti_windup: true\n"
        "current: {speed: 0.0, direction_deg: 0.0}\ninitial: {n: 0.0, e: 0.0, psi_deg: 0.0}\n"
    )
    s = load_scenario(path)
    for t in (0.0, 1 / 3, 0.34, 2.0, 7.0 / 3.0, 9.99):
        assert s.step_of(t) == step_at(t, 3.0) == step_of_ns(round(t * 1e9), 3.0)


def test_hull_encloses_the_thrusters_and_arrows_scale_with_force():
    thr = x_configuration()
    pos = [t.position for t in thr.thrusters]
    hull = hull_outline(pos)
    assert np.allclose(hull[0], hull[-1])
    assert hull[:, 0].max() > 0.4 and hull[:, 1].max() > 0.6
    eta = (10.0, -5.0, math.pi / 2)
    # At psi = 90 deg, body forward is east: (x, y) -> (n, e) = (n0 - y, e0 + x).
    np.testing.assert_allclose(body_to_world([(1.0, 0.0), (0.0, 1.0)], eta), [(10.0, -4.0), (9.0, -5.0)], atol=1e-12)
    dirs = [t.direction for t in thr.thrusters]
    arrows = thrust_arrows(pos, dirs, [150.0, -75.0, 0.0, 150.0], [150.0] * 4, (0.0, 0.0, 0.0), 1.0)
    lengths = np.linalg.norm(arrows[:, 1] - arrows[:, 0], axis=1)
    np.testing.assert_allclose(lengths, [1.0, 0.5, 0.0, 1.0], atol=1e-12)
    # A pull points against the thruster's direction.
    assert np.dot(arrows[1, 1] - arrows[1, 0], dirs[1]) < 0
