"""guidance.py: Serret-Frenet tracking errors and 3D LOS guidance (spec §3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auv3d.sim import guidance as gd
from auv3d.sim.simulator import Simulator
from auv3d.world.path import QPMIPath, random_waypoints
from auv3d.world.scenarios import TEST_PATH_WAYPOINTS

DELTA = gd.LOOKAHEAD
FORWARD = np.array([1.0, 0.0, 0.0])


def test_lookahead_default():
    assert DELTA == 3.0


@given(y=st.floats(0.1, 20.0), x=st.floats(5.0, 90.0))
@settings(max_examples=50)
def test_starboard_offset_on_straight_path(straight_path, y, x):
    g = gd.guidance(straight_path, [x, y, 0.0], FORWARD)
    assert g.u == pytest.approx(x, abs=1e-9)
    assert g.e == pytest.approx(y, abs=1e-9) and g.e > 0
    assert g.h == pytest.approx(0.0, abs=1e-9)
    assert g.chi_p == pytest.approx(0.0, abs=1e-12) and g.upsilon_p == pytest.approx(0.0, abs=1e-12)
    assert g.chi_d < g.chi_p  # steer back to port
    assert g.chi_d == pytest.approx(math.atan(-y / DELTA))
    assert g.upsilon_d == pytest.approx(0.0, abs=1e-9)
    assert g.chi_err == pytest.approx(g.chi_d)  # heading north: chi = 0


@given(z=st.floats(0.1, 20.0), x=st.floats(5.0, 90.0))
@settings(max_examples=50)
def test_below_path_on_straight_path(straight_path, z, x):
    g = gd.guidance(straight_path, [x, 0.0, z], FORWARD)
    assert g.h == pytest.approx(z, abs=1e-9) and g.h > 0
    assert g.e == pytest.approx(0.0, abs=1e-9)
    assert g.upsilon_d > g.upsilon_p  # climb back up
    assert g.upsilon_d == pytest.approx(math.atan(z / DELTA))
    assert g.chi_d == pytest.approx(0.0, abs=1e-9)


def test_elevation_law_uses_cross_track_in_denominator(straight_path):
    g = gd.guidance(straight_path, [30.0, 4.0, 2.0], FORWARD)
    assert g.upsilon_d == pytest.approx(math.atan(2.0 / math.sqrt(4.0**2 + DELTA**2)))
    assert g.chi_d == pytest.approx(math.atan(-4.0 / DELTA))


def test_course_and_elevation_of_vehicle_velocity(straight_path):
    # Vehicle moving north-east and climbing (z decreasing)
    v = np.array([1.0, 1.0, -math.sqrt(2.0)])
    g = gd.guidance(straight_path, [30.0, 0.0, 0.0], v)
    assert g.chi_err == pytest.approx(0.0 - math.pi / 4)
    assert g.upsilon_err == pytest.approx(0.0 - math.pi / 4)


def test_errors_are_wrapped():
    """Path heading south (chi_p = pi), vehicle heading just past -pi: the course error is
    the small angle between them, not ~2 pi."""
    south = QPMIPath([(0, 0, 0), (-50, 0, 0), (-100, 0, 0)])
    v = np.array([-math.cos(0.1), -math.sin(0.1), 0.0])  # chi = -pi + 0.1
    g = gd.guidance(south, [-30.0, 0.0, 0.0], v)
    assert abs(g.chi_p) == pytest.approx(math.pi)
    assert g.chi_err == pytest.approx(-0.1, abs=1e-9)
    v = np.array([-math.cos(0.1), math.sin(0.1), 0.0])  # chi = pi - 0.1
    assert gd.guidance(south, [-30.0, 0.0, 0.0], v).chi_err == pytest.approx(0.1, abs=1e-9)
    # Vertical: vehicle diving steeply on a climbing path
    climb = QPMIPath([(0, 0, 0), (10, 0, -10), (20, 0, -20)])
    g = gd.guidance(climb, [5.0, 0.0, -5.0], np.array([-1.0, 0.0, 3.0]))
    assert -math.pi <= g.upsilon_err < math.pi
    assert g.upsilon_err == pytest.approx(math.pi / 4 - math.atan2(-3.0, 1.0), abs=1e-9)


@given(st.integers(0, 2**32 - 1), st.floats(0.05, 0.95),
       st.lists(st.floats(-3, 3), min_size=3, max_size=3), st.floats(-math.pi, math.pi),
       st.floats(-1.0, 1.0))  # fmt: skip
def test_errors_are_the_normal_offset(seed, f, offset, chi, ups):
    """At the closest point the along-track error vanishes: |(e, h)| = |p - P(u)|.
    (Global search: the offset is arbitrary, so the foot point may lie outside a warm-start
    window around u0.)"""
    path = QPMIPath(random_waypoints(np.random.default_rng(seed)))
    u0 = f * path.length
    p = path.position(u0) + np.array(offset)
    v = np.array([math.cos(chi) * math.cos(ups), math.sin(chi) * math.cos(ups), -math.sin(ups)])
    g = gd.guidance(path, p, v)
    r = p - path.position(g.u)
    assert math.hypot(g.e, g.h) == pytest.approx(np.linalg.norm(r), abs=1e-6)
    assert abs(r @ path.derivative(g.u)) < 1e-6 * (1 + np.linalg.norm(r))
    for a in (g.chi_err, g.upsilon_err):
        assert -math.pi <= a < math.pi
    assert g.chi_err == pytest.approx(
        (g.chi_d - math.atan2(v[1], v[0]) + math.pi) % (2 * math.pi) - math.pi, abs=1e-12
    )


def test_guidance_rejects_bad_shapes(straight_path):
    with pytest.raises(ValueError, match="shape"):
        gd.guidance(straight_path, [0.0, 0.0], FORWARD)
    with pytest.raises(ValueError, match="shape"):
        gd.guidance(straight_path, [0.0, 0.0, 0.0], [1.0, 0.0])


def test_simulator_track_agrees_with_single_vehicle_guidance():
    """PathBatch + track_batch inside the simulator give what `guidance()` gives per vehicle
    with the same warm start (a global search at reset)."""
    rng = np.random.default_rng(11)
    paths = [QPMIPath(TEST_PATH_WAYPOINTS)] + [
        QPMIPath(random_waypoints(rng, n=n)) for n in (3, 5, 7)
    ]
    sim = Simulator(paths)
    for i, path in enumerate(paths):
        x0 = np.zeros(12)
        x0[:3] = path.position(rng.uniform(0, 20)) + rng.normal(0, 2, 3)
        x0[3:6] = rng.uniform(-0.3, 0.3, 3)
        x0[6] = 1.0
        sim.reset(i, x0, current=(rng.uniform(0, 0.8), rng.uniform(-3, 3), rng.uniform(-0.7, 0.7)))
    # A reset searches the whole path; later steps are warm-started from the last answer
    guess = np.array([path.closest(sim.x[i, :3]) for i, path in enumerate(paths)])
    for _ in range(60):
        for i, path in enumerate(paths):
            g = gd.guidance(path, sim.x[i, :3], sim.v_n[i], u_guess=float(guess[i]),
                            lookahead=sim.lookahead)  # fmt: skip
            np.testing.assert_allclose(sim.track[i, : gd.DIST_END], g, rtol=0, atol=1e-9)
            np.testing.assert_allclose(sim.tracking(i), g, rtol=0, atol=1e-9)
            assert sim.track[i, gd.DIST_END] == pytest.approx(
                np.linalg.norm(sim.x[i, :3] - path.waypoints[-1])
            )
        guess = sim.track[:, gd.U].copy()
        sim.step(rng.uniform(-0.5, 0.5, (len(paths), 2)))
    assert np.all(sim.track[:, gd.U] > 5.0)  # the vehicles made progress along their paths
