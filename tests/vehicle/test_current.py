"""current.py: Gauss-Markov current speed and its NED direction (spec §2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from auv3d.vehicle.current import (
    CurrentParams,
    GaussMarkovCurrent,
    current_velocity_ned,
    gauss_markov_step,
)


@given(
    st.floats(0.5, 1.0),  # V
    st.floats(-10.0, 10.0),  # xi (even extreme draws)
    st.floats(0.0, 1.0),  # mu
    st.floats(0.0, 1.0),  # sigma
    st.floats(0.01, 1.0),  # h
)
def test_gauss_markov_step_stays_within_limits(V, xi, mu, sigma, h):
    V_new = gauss_markov_step(V, xi, mu, sigma, h, 0.5, 1.0)
    assert 0.5 <= V_new <= 1.0
    unclipped = V - h * mu * V + sigma * math.sqrt(h) * xi
    assert V_new == pytest.approx(min(max(unclipped, 0.5), 1.0))


def _stationary_variance(h: float, mu: float, sigma: float, seed: int) -> float:
    rng = np.random.default_rng(seed)
    n = round(20000.0 / h)  # 20 000 s, about 4000 correlation times 1/mu
    xi = rng.standard_normal(n)
    V, out = 0.0, np.empty(n)
    for k in range(n):
        V = gauss_markov_step(V, xi[k], mu, sigma, h, -1e3, 1e3)  # wide: never clipped
        out[k] = V
    return float(out[round(50.0 / h) :].var())


def test_gauss_markov_variance_independent_of_step():
    """Noise scaled by sqrt(h) (spec §10.6): the stationary variance sigma^2 / (2 mu) does not
    depend on h. Without the scaling it would double when h is halved."""
    mu, sigma = 0.2, 0.1
    var_ct = sigma**2 / (2 * mu)
    v1 = _stationary_variance(0.1, mu, sigma, seed=1234)
    v2 = _stationary_variance(0.05, mu, sigma, seed=1234)
    assert v1 == pytest.approx(var_ct, rel=0.12)
    assert v2 == pytest.approx(var_ct, rel=0.12)
    assert v1 / v2 == pytest.approx(1.0, rel=0.12)


def test_same_seed_same_sequence():
    def run(seed):
        c = GaussMarkovCurrent(0.75, 0.3, 0.1, CurrentParams())
        rng = np.random.default_rng(seed)
        out = []
        for _ in range(200):
            c.step(0.1, rng)
            out.append(c.V)
        return np.array(out)

    a, b, c = run(7), run(7), run(8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.min() >= 0.5 and a.max() <= 1.0
    assert a.std() > 0  # the speed actually varies


@given(st.floats(0.0, 2.0), st.floats(-math.pi, math.pi), st.floats(-math.pi, math.pi))
def test_current_velocity_magnitude(V, alpha, beta):
    v = current_velocity_ned(V, alpha, beta)
    assert np.linalg.norm(v) == pytest.approx(V, abs=1e-12)


def test_current_velocity_direction():
    np.testing.assert_allclose(current_velocity_ned(1.0, 0.0, 0.0), [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(current_velocity_ned(1.0, 0.0, math.pi / 2), [0, 1, 0], atol=1e-15)
    # alpha > 0 points the current down (+z in NED)
    np.testing.assert_allclose(current_velocity_ned(2.0, math.pi / 2, 0.0), [0, 0, 2], atol=1e-15)


def test_constant_current_stays_constant():
    c = GaussMarkovCurrent.constant(0.75, math.pi / 4, math.pi / 6)
    v0 = c.velocity_ned()
    rng = np.random.default_rng(0)
    for _ in range(100):
        c.step(0.1, rng)
    assert c.V == 0.75
    np.testing.assert_array_equal(c.velocity_ned(), v0)


def test_random_current_draws_within_expert_ranges():
    rng = np.random.default_rng(3)
    draws = [GaussMarkovCurrent.random(rng) for _ in range(200)]
    V = np.array([d.V for d in draws])
    alpha = np.array([d.alpha for d in draws])
    beta = np.array([d.beta for d in draws])
    assert V.min() >= 0.5 and V.max() <= 1.0
    assert np.abs(alpha).max() <= math.pi and np.abs(beta).max() <= math.pi / 4
    assert alpha.std() > 1.0  # covers the circle, not a constant


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mu": -0.1}, "mu"),
        ({"sigma": float("nan")}, "sigma"),
        ({"V_min": 1.0, "V_max": 0.5}, "V_min"),
    ],
)
def test_current_params_reject_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CurrentParams(**kwargs)
