"""path.py: QPMI path geometry, closest point and random waypoints (spec §3, §8)."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auv3d.world.path import PathBatch, QPMIPath, random_waypoints
from auv3d.world.scenarios import TEST_PATH_WAYPOINTS

seeds = st.integers(0, 2**32 - 1)
fractions = st.floats(0.0, 1.0)


@st.composite
def paths(draw):
    """The paper's test path or a random training path (spec §8) from a drawn seed."""
    seed = draw(st.one_of(st.none(), seeds))
    if seed is None:
        return QPMIPath(TEST_PATH_WAYPOINTS)
    return QPMIPath(random_waypoints(np.random.default_rng(seed)))


def near_point(path: QPMIPath, u0: float, offset: np.ndarray, distance: float) -> np.ndarray:
    """A point `distance` m from P(u0), perpendicular to the tangent there."""
    t = path.derivative(u0)
    t = t / np.linalg.norm(t)
    n = offset - (offset @ t) * t
    if np.linalg.norm(n) < 1e-6:
        n = np.cross(t, [0.0, 0.0, 1.0])
    return path.position(u0) + distance * n / np.linalg.norm(n)


# ------------------------------------------------------------------------------------------
# Geometry
# ------------------------------------------------------------------------------------------


@given(paths())
@settings(max_examples=50)
def test_passes_through_every_waypoint(path):
    np.testing.assert_allclose(path.position(path.knots), path.waypoints, atol=1e-9)
    np.testing.assert_allclose(path.knots[1:] - path.knots[:-1],
                               np.linalg.norm(np.diff(path.waypoints, axis=0), axis=1))  # fmt: skip
    assert path.length == path.knots[-1]


@given(paths())
@settings(max_examples=50)
def test_c1_at_the_knots(path):
    eps = 1e-7
    for u in path.knots[1:-1]:
        np.testing.assert_allclose(path.position(u - eps), path.position(u + eps), atol=1e-6)
        np.testing.assert_allclose(path.derivative(u - eps), path.derivative(u + eps), atol=1e-6)


@given(paths(), fractions)
def test_derivative_matches_finite_difference(path, f):
    d = 1e-5
    u = d + f * (path.length - 2 * d)
    fd = (path.position(u + d) - path.position(u - d)) / (2 * d)
    np.testing.assert_allclose(path.derivative(u), fd, atol=1e-6)


@given(paths(), st.integers(0, 10), fractions)
def test_second_derivative_matches_finite_difference(path, span, f):
    d = 1e-5
    k = span % (path.n - 1)  # P'' jumps at the knots: stay inside one span
    u0, u1 = path.knots[k] + 3 * d, path.knots[k + 1] - 3 * d
    u = u0 + f * (u1 - u0)
    fd = (path.derivative(u + d) - path.derivative(u - d)) / (2 * d)
    np.testing.assert_allclose(path.second_derivative(u), fd, atol=1e-6)


def test_straight_waypoints_give_a_straight_path(straight_path):
    us = np.linspace(0, straight_path.length, 101)
    P = straight_path.position(us)
    np.testing.assert_allclose(P[:, 0], us, atol=1e-12)
    np.testing.assert_allclose(P[:, 1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(straight_path.derivative(us), np.tile([1.0, 0, 0], (101, 1)),
                               atol=1e-12)  # fmt: skip


def test_parameter_clamped_to_path(test_path):
    np.testing.assert_allclose(test_path.position(-5.0), test_path.waypoints[0], atol=1e-12)
    np.testing.assert_allclose(test_path.position(test_path.length + 5.0),
                               test_path.waypoints[-1], atol=1e-12)  # fmt: skip


def test_vectorised_evaluation_shapes(test_path):
    us = np.linspace(0, test_path.length, 6).reshape(2, 3)
    P = test_path.position(us)
    assert P.shape == (2, 3, 3) and test_path.position(1.0).shape == (3,)
    np.testing.assert_array_equal(P[1, 2], test_path.position(us[1, 2]))
    with pytest.raises(ValueError, match="NaN or inf"):
        test_path.position([0.0, np.nan])


@given(paths(), fractions)
def test_direction_angles_consistent_with_derivative(path, f):
    u = f * path.length
    chi_p, ups_p = path.direction_angles(u)
    t = path.derivative(u)
    t = t / np.linalg.norm(t)
    # The unit tangent is the x axis of R_zyx(0, upsilon_p, chi_p)
    expected = [math.cos(chi_p) * math.cos(ups_p), math.sin(chi_p) * math.cos(ups_p),
                -math.sin(ups_p)]  # fmt: skip
    np.testing.assert_allclose(t, expected, atol=1e-12)


def test_direction_angles_signs():
    climbing = QPMIPath([(0, 0, 0), (10, 0, -10), (20, 0, -20)])  # up is -z
    chi, ups = climbing.direction_angles(5.0)
    assert chi == pytest.approx(0.0, abs=1e-12) and ups == pytest.approx(math.pi / 4)
    east = QPMIPath([(0, 0, 0), (0, 10, 0), (0, 20, 0)])
    assert east.direction_angles(5.0) == pytest.approx((math.pi / 2, 0.0), abs=1e-12)


@given(paths())
@settings(max_examples=30)
def test_arc_length(path):
    us = np.linspace(0, path.length, 200_001)
    polyline = float(np.linalg.norm(np.diff(path.position(us), axis=0), axis=1).sum())
    assert path.arc_length >= path.length
    assert path.arc_length == pytest.approx(polyline, rel=1e-6)


# ------------------------------------------------------------------------------------------
# Closest point
# ------------------------------------------------------------------------------------------


@given(paths(), fractions, st.floats(-1.5, 1.5))
def test_closest_of_a_path_point_is_itself(path, f, g):
    u0 = f * path.length
    p = path.position(u0)
    for guess in (u0 + g, None):
        u = path.closest(p, guess)
        assert np.linalg.norm(path.position(u) - p) < 1e-3
        assert abs(u - u0) < 1e-3


@given(
    paths(),
    fractions,
    st.lists(st.floats(-1, 1), min_size=3, max_size=3).map(np.array),
    st.floats(0.0, 3.0),
    st.floats(-1.5, 1.5),
)
@settings(max_examples=60)
def test_closest_beats_dense_brute_force(path, f, offset, distance, g):
    u0 = f * path.length
    p = near_point(path, u0, offset, distance)
    us = np.linspace(0.0, path.length, round(path.length / 1e-3) + 1)
    d_brute = np.linalg.norm(path.position(us) - p, axis=1).min()
    for guess in (u0 + g, None):
        u = path.closest(p, guess)
        assert 0.0 <= u <= path.length
        d = np.linalg.norm(path.position(u) - p)
        assert d <= d_brute + 1e-6


@given(
    paths(),
    st.lists(st.floats(-300, 300), min_size=3, max_size=3).map(np.array),
    st.one_of(st.none(), fractions),
)
def test_closest_in_range_for_any_point(path, p, f):
    """Far points, points behind the start or past the end: u stays in [0, length]."""
    guess = None if f is None else f * path.length
    u = path.closest(p, guess)
    assert 0.0 <= u <= path.length


@given(paths(), st.lists(st.floats(-300, 300), min_size=3, max_size=3).map(np.array),
       st.floats(-20.0, 20.0))  # fmt: skip
@settings(max_examples=50)
def test_closest_in_range_for_guess_outside_the_path(path, p, g):
    """spec §10.5: the search may never leave [0, length], also when the warm start lies
    outside it (e.g. a guess from a previous, longer path)."""
    guess = -abs(g) - 1e-3 if g < 0 else path.length + g + 1e-3
    u = path.closest(p, guess)
    assert 0.0 <= u <= path.length


def test_closest_clamps_at_the_ends(test_path):
    assert test_path.closest(np.array([-10.0, -3.0, 0.0])) == 0.0
    assert test_path.closest(np.array([170.0, 0.0, 0.0])) == pytest.approx(test_path.length)
    # warm-started near the end, the vehicle past the last waypoint
    L = test_path.length
    assert test_path.closest(np.array([170.0, 0.0, 0.0]), L - 1.0) == pytest.approx(L)


def test_warm_start_does_not_jump_on_a_hairpin(hairpin_path):
    """Driving along the first leg 4 m off it, 2 m from the returning leg: the warm-started
    projection stays on the first leg, while a global search jumps to the other."""
    path = hairpin_path
    u = 0.0
    for x in np.arange(1.0, 18.0, 0.2):
        p = np.array([x, 4.0, 0.0])
        u_new = path.closest(p, u)
        assert u_new == pytest.approx(x, abs=0.05)  # u ~ x on the first leg
        assert u_new >= u - 1e-9  # progress never runs backwards here
        u = u_new
        u_global = path.closest(p)
        assert u_global > path.knots[4]  # the global minimum is on the returning leg
        assert np.linalg.norm(path.position(u_global) - p) < np.linalg.norm(path.position(u) - p)


def test_path_batch_closest_matches_single_paths():
    rng = np.random.default_rng(5)
    singles = [QPMIPath(TEST_PATH_WAYPOINTS), QPMIPath(random_waypoints(rng, n=4)),
               QPMIPath(random_waypoints(rng, n=7))]  # fmt: skip
    batch = PathBatch(singles)
    np.testing.assert_allclose(batch.length, [p.length for p in singles])
    for _ in range(20):
        guess = np.array([rng.uniform(0, p.length) for p in singles])
        pts = np.array(
            [p.position(g) + rng.normal(0, 2, 3) for p, g in zip(singles, guess, strict=True)]
        )
        out = batch.closest(pts, guess)
        expected = [p.closest(q, g) for p, q, g in zip(singles, pts, guess, strict=True)]
        np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)
        assert np.all(out <= batch.length)


def test_path_batch_widens_for_a_longer_path():
    # (a replanner's plan mid-episode may have more waypoints than any path at the reset;
    # tests/envs/test_reroute.py checks that the other paths stay as they were)
    batch = PathBatch([QPMIPath(TEST_PATH_WAYPOINTS)])
    longer = QPMIPath(random_waypoints(np.random.default_rng(0), n=7))
    batch.set(0, longer)
    assert batch.knots.shape[1] == 7 and batch.arrays.knots is batch.knots
    np.testing.assert_array_equal(batch.knots[0], longer.knots)
    with pytest.raises(ValueError, match="at least one"):
        PathBatch([])


# ------------------------------------------------------------------------------------------
# Random waypoints, validation, pickling
# ------------------------------------------------------------------------------------------


@given(seeds)
@settings(max_examples=50)
def test_random_waypoints(seed):
    wp = random_waypoints(np.random.default_rng(seed))
    assert wp.shape == (7, 3)
    np.testing.assert_array_equal(wp[0], 0.0)
    steps = np.diff(wp, axis=0)
    np.testing.assert_allclose(np.linalg.norm(steps, axis=1), 50.0, rtol=1e-12)
    azimuth = np.degrees(np.arctan2(steps[:, 1], steps[:, 0]))
    elevation = np.degrees(np.arctan2(-steps[:, 2], np.hypot(steps[:, 0], steps[:, 1])))
    assert np.abs(azimuth).max() <= 45.0 + 1e-9
    assert np.abs(elevation).max() <= 45.0 + 1e-9
    np.testing.assert_array_equal(wp, random_waypoints(np.random.default_rng(seed)))
    assert not np.array_equal(wp, random_waypoints(np.random.default_rng(seed + 1)))


def test_compiled_geometry_and_waypoints_are_the_numpy_formulas_to_the_bit():
    """QPMIPath's knots and quadratics and random_waypoints' chain are compiled (an episode
    draw builds several); they equal their NumPy statements bit for bit, signed zeros
    included, so seeded episodes are the same as before."""
    for seed in range(300):
        n = 3 + seed % 20
        seg, az, el = 1.0 + seed % 70, float(seed % 90), float(seed % 3) * 20.0
        wp = random_waypoints(np.random.default_rng(seed), n, seg, az, el)
        r = np.random.default_rng(seed)
        a = np.radians(r.uniform(-az, az, n - 1))
        e = np.radians(r.uniform(-el, el, n - 1))
        steps = seg * np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), -np.sin(e)], 1)
        want = np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])
        np.testing.assert_array_equal(wp, want)
        np.testing.assert_array_equal(np.signbit(wp), np.signbit(want))
        wp = wp * (0.01 + seed % 7) + np.array([seed, -2.0 * seed, 0.5 * seed])
        path = QPMIPath(wp)
        knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(wp, axis=0), axis=1))])
        d0, d1 = np.diff(knots)[:-1, None], np.diff(knots)[1:, None]
        s0, s1 = (wp[1:-1] - wp[:-2]) / d0, (wp[2:] - wp[1:-1]) / d1
        qa = (s1 - s0) / (d0 + d1)
        np.testing.assert_array_equal(path.knots, knots)
        np.testing.assert_array_equal(path.qa, qa)
        np.testing.assert_array_equal(path.qb, s1 - qa * d1)
        np.testing.assert_array_equal(path.qc, wp[1:-1])


def test_random_waypoints_spread():
    rng = np.random.default_rng(0)
    steps = np.concatenate([np.diff(random_waypoints(rng), axis=0) for _ in range(100)])
    azimuth = np.degrees(np.arctan2(steps[:, 1], steps[:, 0]))
    assert azimuth.min() < -40 and azimuth.max() > 40  # U(-45, 45), not a narrow cone
    assert (steps[:, 2] < 0).any() and (steps[:, 2] > 0).any()  # climbs and dives
    with pytest.raises(ValueError, match="n >= 3"):
        random_waypoints(rng, n=2)


@pytest.mark.parametrize(
    ("waypoints", "match"),
    [
        ([(0, 0, 0), (1, 0, 0)], "at least 3 waypoints"),
        ([(0, 0, 0), (1, 0, 0), (1, 0, 0), (2, 0, 0)], "waypoints 1 and 2 coincide"),
        ([(0, 0, 0), (1, 0, 0), (2, np.nan, 0)], "waypoint 2 contains NaN or inf"),
        ([(0, 0, 0), (np.inf, 0, 0), (2, 0, 0)], "waypoint 1 contains NaN or inf"),
        ([(0, 0), (1, 0), (2, 0)], r"shape \(n, 3\)"),
        ([0.0, 1.0, 2.0], r"shape \(n, 3\)"),
        ([(0, 0, 0), (1, 0), (2, 0, 0)], "waypoints must"),
        ("abc", "waypoints must"),
    ],
)
def test_bad_waypoints_raise(waypoints, match):
    with pytest.raises(ValueError, match=match):
        QPMIPath(waypoints)


@pytest.mark.parametrize("p", [np.zeros(2), np.array([0.0, np.nan, 0.0]), np.zeros((1, 3))])
def test_closest_rejects_bad_point(test_path, p):
    with pytest.raises(ValueError, match="finite"):
        test_path.closest(p)


def test_waypoints_read_only(test_path):
    with pytest.raises(ValueError):
        test_path.waypoints[0, 0] = 1.0


def test_pickle_round_trip(test_path):
    clone = pickle.loads(pickle.dumps(test_path))
    assert isinstance(clone, QPMIPath)
    np.testing.assert_array_equal(clone.waypoints, test_path.waypoints)
    us = np.linspace(0, test_path.length, 50)
    np.testing.assert_array_equal(clone.position(us), test_path.position(us))
    np.testing.assert_array_equal(clone.derivative(us), test_path.derivative(us))
    assert clone.closest(np.array([40.0, 10.0, 2.0])) == test_path.closest(
        np.array([40.0, 10.0, 2.0])
    )
