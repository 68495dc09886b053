"""scenarios.py: the fixed test scenarios and start states (spec §8)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv3d.world.path import QPMIPath
from auv3d.world.scenarios import start_state
from auv3d.world.scenarios import test_path as make_test_path


def test_test_path_waypoints_and_start():
    sc = make_test_path()
    np.testing.assert_array_equal(
        sc.path.waypoints, [(0, 0, 0), (50, 15, 5), (80, 5, -5), (120, 10, 0), (150, 0, 0)]
    )
    assert sc.current == (0.0, 0.0, 0.0) and sc.current_params is None
    assert sc.obstacle_centers.shape == (0, 3) and sc.obstacle_radii.shape == (0,)
    np.testing.assert_array_equal(sc.x0[:3], 0.0)
    np.testing.assert_array_equal(sc.x0[6:], 0.0)  # at rest


def test_start_state_aligned_with_path():
    path = QPMIPath([(0, 0, 0), (30, 30, -10), (60, 40, -20)])
    x0 = start_state(path, position=[-5.0, 2.0, 1.0])
    chi_p, ups_p = path.direction_angles(0.0)
    np.testing.assert_array_equal(x0[:3], [-5.0, 2.0, 1.0])
    assert x0[3] == 0.0 and x0[4] == pytest.approx(ups_p) and x0[5] == pytest.approx(chi_p)
    assert ups_p > 0 and 0 < chi_p < math.pi / 2  # climbing towards north-east
    # The body x axis points along the path tangent
    t = path.derivative(0.0)
    nose = np.array([math.cos(x0[5]) * math.cos(x0[4]), math.sin(x0[5]) * math.cos(x0[4]),
                     -math.sin(x0[4])])  # fmt: skip
    np.testing.assert_allclose(nose, t / np.linalg.norm(t), atol=1e-12)
