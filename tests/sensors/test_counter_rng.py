"""Counter-based random numbers: SplitMix64 to the bit, uniforms and ziggurat normals with the
right distribution, draws that depend on their counter only, and keys that cost the env's
generator one draw."""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy import stats

from auv3d.sensors.counter_rng import _ZR, _ZX, episode_keys, normal, uniform
from auv3d.vehicle.rotations import NEAR_RAD, sin_cos_near

MASK = 2**64 - 1


def splitmix64(seed: int, count: int) -> list[int]:
    """The reference generator in Python integers (Steele, Lea and Flood, 2014)."""
    out, s = [], seed
    for _ in range(count):
        s = (s + 0x9E3779B97F4A7C15) & MASK
        z = ((s ^ (s >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        out.append(z ^ (z >> 31))
    return out


@njit(cache=True)
def _draw(key, counters, gaussian):
    out = np.empty(counters.size)
    for i in range(counters.size):
        out[i] = normal(key, counters[i]) if gaussian else uniform(key, counters[i])
    return out


def test_uniforms_are_splitmix64_read_by_counter():
    assert splitmix64(0, 1)[0] == 0xE220A8397B1DCDAF  # the published first output for seed 0
    for seed in (0, 12345, 2**64 - 1):
        ref = [((z >> 11) + 0.5) / 2**53 for z in splitmix64(seed, 50)]
        got = _draw(np.uint64(seed), np.arange(50), False)
        np.testing.assert_array_equal(got, ref)
    # any order, any subset: number k is number k
    got = _draw(np.uint64(7), np.array([49, 3, 3, 0]), False)
    ref = [((z >> 11) + 0.5) / 2**53 for z in splitmix64(7, 50)]
    np.testing.assert_array_equal(got, [ref[49], ref[3], ref[3], ref[0]])


def test_uniforms_fill_the_open_unit_interval_evenly():
    u = _draw(np.uint64(99), np.arange(400_000), False)
    assert 0.0 < u.min() and u.max() < 1.0
    assert stats.kstest(u, "uniform").pvalue > 1e-3


def test_ziggurat_normals_have_the_normal_distribution_tails_included():
    w = _draw(np.uint64(2024), np.arange(2_000_000), True)
    assert stats.kstest(w, "norm").pvalue > 1e-3
    n = w.size
    assert abs(w.mean()) < 4 / math.sqrt(n) and abs(w.std() - 1) < 4 / math.sqrt(2 * n)
    for t in (1.0, 2.0, 3.0, _ZR, 4.0):  # the tail beyond r = 3.654 has its own sampler
        p = math.erfc(t / math.sqrt(2))  # P(|w| > t)
        assert abs(np.mean(np.abs(w) > t) - p) < 5 * math.sqrt(p * (1 - p) / n), t
    assert np.abs(w).max() > 4.5  # the tail is reached


def test_ziggurat_layers_have_equal_areas():
    f = np.exp(-0.5 * _ZX**2)
    v = _ZX[1] * f[1] + math.sqrt(math.pi / 2) * math.erfc(_ZR / math.sqrt(2))
    areas = _ZX[1:-1] * (f[2:] - f[1:-1])  # layer i: width x[i], height f(x[i+1]) - f(x[i])
    np.testing.assert_allclose(areas, v, rtol=1e-9)
    assert _ZX[-1] == 0.0 and np.all(np.diff(_ZX[1:]) < 0)


def test_a_draw_depends_on_its_key_and_counter_only():
    key = np.uint64(31337)
    w = _draw(key, np.arange(10_000), True)
    np.testing.assert_array_equal(_draw(key, np.arange(10_000)[::-1], True), w[::-1])
    other = _draw(np.uint64(31338), np.arange(10_000), True)
    assert abs(np.corrcoef(w, other)[0, 1]) < 4 / math.sqrt(w.size)
    assert abs(np.corrcoef(w[1:], w[:-1])[0, 1]) < 4 / math.sqrt(w.size)


def test_episode_keys_cost_one_draw_of_the_env_generator():
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    one, three = np.zeros(1, dtype=np.uint64), np.zeros(3, dtype=np.uint64)
    episode_keys(a, one)
    episode_keys(b, three)
    assert one[0] == three[0] and len(set(three.tolist())) == 3
    assert a.random() == b.random()  # the generators stay in step


def test_sin_cos_near_is_libm_within_rounding():
    rng = np.random.default_rng(0)
    a0 = rng.uniform(-math.pi, math.pi, 2000)
    d = rng.uniform(-1, 1, 2000) * NEAR_RAD * np.array([1.0, 0.999, 1e-3, 1e-9] * 500)
    for x0, dx in zip(a0, d, strict=True):
        s, c = sin_cos_near(x0 + dx, x0, math.sin(x0), math.cos(x0))
        assert abs(s - math.sin(x0 + dx)) < 5e-16 and abs(c - math.cos(x0 + dx)) < 5e-16
    s, c = sin_cos_near(3.0, 0.0, 0.0, 1.0)  # far: libm's own
    assert (s, c) == (math.sin(3.0), math.cos(3.0))
