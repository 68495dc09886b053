"""Domain randomisation: the scaled model is the nominal one bit for bit at 1, each factor
acts on its own term, and per-episode draws stay inside their bounds."""

from __future__ import annotations

import numpy as np
import pytest

from auv3d.envs.config import EnvConfig
from auv3d.envs.core import AUVBatch
from auv3d.vehicle.dynamics import (
    VehicleModel,
    derivative_kernel,
    derivative_scaled,
    rk4_kernel,
    rk4_scaled,
)
from auv3d.vehicle.randomization import RandomizationConfig


def _random_states(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    x = rng.normal(0, 1, (n, 12)) * [5, 5, 5, 0.3, 0.3, 3, 1.5, 0.3, 0.3, 0.5, 0.5, 0.5]
    tau = np.column_stack([rng.uniform(0, 14, n), rng.uniform(-0.5, 0.5, (n, 2))])
    vc = rng.normal(0, 0.5, (n, 3))
    return x, tau, vc


def test_unit_scales_are_the_nominal_model_bit_for_bit():
    m = VehicleModel.of(None)
    a, b = np.empty(12), np.empty(12)
    for x, tau, vc in zip(*_random_states(200), strict=True):
        derivative_kernel(x, tau, vc, m.coef, m.M_inv, a)
        derivative_scaled(x, tau, vc, m.coef, m.M_inv, 1.0, 1.0, 1.0, b)
        assert np.array_equal(a, b)
        rk4_kernel(x, tau, vc, 0.1, m.coef, m.M_inv, np.empty((5, 12)), a)
        rk4_scaled(x, tau, vc, 0.1, m.coef, m.M_inv, 1.0, 1.0, 1.0, np.empty((5, 12)), b)
        assert np.array_equal(a, b)


def test_each_scale_acts_on_its_term():
    m = VehicleModel.of(None)
    x = np.zeros(12)  # at rest, level: no Coriolis, damping or fin lift; thrust and restoring
    tau = np.array([10.0, 0.3, 0.2])
    base, heavy = np.empty(12), np.empty(12)
    derivative_scaled(x, tau, np.zeros(3), m.coef, m.M_inv, 1.0, 1.0, 1.0, base)
    derivative_scaled(x, tau, np.zeros(3), m.coef, m.M_inv, 2.0, 1.0, 1.0, heavy)
    np.testing.assert_allclose(heavy[6:], base[6:] / 2, rtol=1e-14, atol=1e-15)
    # at rest neither damping nor fins do anything
    for sc in ((1.0, 3.0, 1.0), (1.0, 1.0, 3.0)):
        other = np.empty(12)
        derivative_scaled(x, tau, np.zeros(3), m.coef, m.M_inv, *sc, other)
        assert np.array_equal(other, base)
    # moving: more damping slows the surge more; more fin lift turns harder
    x[6] = 1.5
    tau = np.array([0.0, 0.3, 0.0])
    d1, d2, f2 = np.empty(12), np.empty(12), np.empty(12)
    derivative_scaled(x, tau, np.zeros(3), m.coef, m.M_inv, 1.0, 1.0, 1.0, d1)
    derivative_scaled(x, tau, np.zeros(3), m.coef, m.M_inv, 1.0, 2.0, 1.0, d2)
    derivative_scaled(x, tau, np.zeros(3), m.coef, m.M_inv, 1.0, 1.0, 2.0, f2)
    assert d2[6] < d1[6] < 0
    assert abs(f2[11]) > 1.5 * abs(d1[11]) > 0


def test_episode_scales_within_bounds_and_one_without():
    bounds = {"inertia": [0.8, 1.2], "damping": [0.7, 1.3], "fins": [0.5, 1.0],
              "thrust": [0.9, 0.9]}  # fmt: skip
    cfg = EnvConfig().replace(randomization=bounds)
    b = AUVBatch(200, "beginner", config=cfg)
    for i in range(200):
        b.seed_env(i, i)
        b.reset_env(i)
    sc = b.sim.scales
    for j, (lo, hi) in enumerate(bounds.values()):
        assert np.all((sc[:, j] >= lo) & (sc[:, j] <= hi))
    assert sc[:, 0].std() > 0.08 and np.all(sc[:, 3] == 0.9)
    # the same seed, the same vehicle; the world (scenario draws) is untouched by the scales
    ref = AUVBatch(3, "beginner")
    again = AUVBatch(3, "beginner", config=cfg)
    for i in range(3):
        ref.seed_env(i, i)
        ref.reset_env(i)
        again.seed_env(i, i)
        again.reset_env(i)
    assert np.array_equal(again.sim.scales, sc[:3])
    assert np.array_equal(ref.sim.x, again.sim.x) and np.all(ref.sim.scales == 1.0)
    # a weaker thruster accelerates slower from rest (full thrust for the first second)
    weak = AUVBatch(3, "beginner", config=EnvConfig().replace(randomization={"thrust": [0.5, 0.5]}))
    for i in range(3):
        weak.seed_env(i, i)
        weak.reset_env(i)
    for _ in range(10):
        ref.step(np.zeros((3, 2)))
        weak.step(np.zeros((3, 2)))
    assert np.all(weak.sim.x[:, 6] < 0.7 * ref.sim.x[:, 6])


def test_current_at_every_level():
    cfg = EnvConfig().replace(randomization={"current_all_levels": True})
    b = AUVBatch(8, "beginner", config=cfg)
    for i in range(8):
        b.seed_env(i, i)
        b.reset_env(i)
    speed0 = np.linalg.norm(b.sim.v_c_n, axis=1)
    assert np.all((speed0 >= 0.5) & (speed0 <= 1.0))
    for _ in range(50):
        b.step(np.zeros((8, 2)))
    assert not np.allclose(np.linalg.norm(b.sim.v_c_n, axis=1), speed0)  # Gauss-Markov


@pytest.mark.parametrize(
    "value, message",
    [([1.2, 0.8], "0 < low <= high"), ([0.0, 1.0], "0 < low <= high"), ("x", r"\[low, high\]")],
)
def test_bad_bounds_are_one_clear_error(value, message):
    with pytest.raises(ValueError, match=message):
        RandomizationConfig(inertia=value)
