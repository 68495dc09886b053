"""Sonar measurement model: range noise, missed and spurious returns match their numbers."""

from __future__ import annotations

import numpy as np

from auv3d.sensors.counter_rng import normal_ppf
from auv3d.sensors.sonar_noise import corrupt_scan

RANGE = 25.0


def _corrupt(dist, s0=0.0, frac=0.0, p_drop=0.0, p_clutter=0.0, seed=0):
    out = np.empty_like(dist)
    corrupt_scan(dist, np.uint64(seed), 0, RANGE, s0, frac, p_drop, p_clutter, out)
    return out


def test_normal_ppf_inverts_the_normal_cdf():
    import math

    for v, x in ((0.5, 0.0), (0.975, 1.959963984540054), (0.01, -2.3263478740408408),
                 (0.999, 3.090232306167813), (0.1587, -0.9998150936147446)):  # fmt: skip
        assert abs(normal_ppf(v) - x) < 1e-8 * max(1.0, abs(x)), v
    vs = np.random.default_rng(0).random(200_000)
    w = np.array([normal_ppf(v) for v in vs[:20_000]])
    assert abs(w.std() - 1) < 0.02 and abs(w.mean()) < 0.02
    assert math.isfinite(normal_ppf(0.0)) and normal_ppf(0.0) < -6.9


def test_range_noise_grows_with_range_as_configured():
    s0, frac = 0.05, 0.01
    for d in (2.0, 10.0, 20.0):
        dist = np.full((400, 400), d)
        out = _corrupt(dist, s0, frac, p_drop=0.02, p_clutter=0.01)
        normal = (out != RANGE) & (out >= d - 6 * (s0 + frac * d))  # neither missed nor clutter
        std = (out - d)[normal].std()
        assert abs(std / (s0 + frac * d) - 1.0) < 0.02, (d, std)
        assert abs((out - d)[normal].mean()) < 0.01


def test_no_noise_is_the_truth_and_misses_stay_misses():
    dist = np.random.default_rng(1).uniform(0, RANGE, (15, 15))
    dist[0] = RANGE
    assert np.array_equal(_corrupt(dist), dist)
    out = _corrupt(dist, 0.5, 0.1)
    assert np.all(out[0] == RANGE)  # noise only on rays that hit
    assert np.all((out >= 0) & (out <= RANGE))


def test_dropout_rate_and_clutter_rate_and_clutter_ranges():
    dist = np.full((500, 500), 10.0)
    out = _corrupt(dist, p_drop=0.02, p_clutter=0.05)
    n = dist.size
    dropped = np.mean(out == RANGE)
    assert abs(dropped - 0.02) < 4 * np.sqrt(0.02 * 0.98 / n)
    nearer = np.mean(out < 10.0)  # clutter in [0, 10) of [0, 25): 0.05 * 10 / 25
    assert abs(nearer - 0.02) < 4 * np.sqrt(0.02 * 0.98 / n)
    # On an empty view every spurious return shows, at a uniform range
    free = _corrupt(np.full((500, 500), RANGE), p_clutter=0.05)
    spurious = free[free < RANGE]
    assert abs(spurious.size / n - 0.05) < 4 * np.sqrt(0.05 * 0.95 / n)
    assert abs(spurious.mean() - RANGE / 2) < 0.3
    assert abs(spurious.std() - RANGE / np.sqrt(12)) < 0.3


def test_persistent_scan_keeps_what_persists_and_drops_one_scan_returns():
    from auv3d.sensors.sonar_noise import persistent_scan

    R, tol = 25.0, 3.0
    hist = np.zeros((2, 1, 5))
    first = np.array([[10.0, R, R, 4.0, 12.0]])  # ray 3: clutter in the reset's scan
    persistent_scan(first, hist, True, R, tol)
    np.testing.assert_array_equal(first, [[10.0, R, R, 4.0, 12.0]])  # a reset: itself
    # ray 0: an obstacle closing in, missed once (second scan); ray 1: clutter once; ray 2: a
    # new obstacle; ray 3: nothing after the reset's clutter; ray 4: an obstacle whose return
    # is cut short by clutter once (second scan)
    seq = [[8.5, 3.0, 8.0, R, 10.5], [R, R, 7.0, R, 2.0], [5.5, R, 5.5, R, 7.5]]
    out = []
    for row in seq:
        img = np.array([row])
        persistent_scan(img, hist, False, R, tol)
        out.append(img[0].tolist())
    assert out[0] == [8.5, R, R, R, 10.5]  # no lag; clutter gone; the new one not yet
    assert out[1] == [8.5, R, 7.0, R, 10.5]  # the miss and the short return held one scan
    assert out[2] == [5.5, R, 5.5, R, 7.5]  # agreeing with the scan before last


def test_sonar_persistence_in_the_env_removes_clutter_from_the_observed_image():
    from auv3d.envs.config import EnvConfig
    from auv3d.envs.core import AUVBatch

    def clutter_cells(tol):
        cfg = EnvConfig().replace(sensors={"noise": 1.0, "sonar_persistence_m": tol})
        b = AUVBatch(64, "beginner", config=cfg)  # open water: every close return is false
        for i in range(64):
            b.seed_env(i, i)
            b.reset_env(i)
        n = 0
        for t in range(1, 101):
            b.step(np.zeros((64, 2)))
            # the reset's scan is not filtered; clutter within tol of the maximum range
            # (closeness < tol / range_m) agrees with "nothing" and stays, by design
            if t >= b.config.sonar.update_period_steps:
                n += int((b.pooled > 0.2).sum())
        assert (b.dist == b.config.sonar.range_m).all()  # nothing there: the truth
        return n

    noisy, filtered = clutter_cells(0.0), clutter_cells(3.0)
    assert noisy > 100 and filtered < noisy / 20, (noisy, filtered)
