"""rotations.py: zyx Euler rotation, rate transform, skew matrices and angle wrapping."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import example, given
from hypothesis import strategies as st

from auv3d.vehicle.rotations import Rzyx, Tzyx, skew, ssa

angle = st.floats(-4 * math.pi, 4 * math.pi, allow_nan=False)
# Away from the zyx singularity at theta = +-90 deg
pitch = st.floats(-1.3, 1.3)
vec3 = st.lists(st.floats(-10, 10), min_size=3, max_size=3).map(np.array)


@given(angle, angle, angle)
def test_Rzyx_is_a_rotation(phi, theta, psi):
    R = Rzyx(phi, theta, psi)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert abs(np.linalg.det(R) - 1.0) < 1e-12


def test_Rzyx_elementary_rotations():
    c, s = math.cos(0.3), math.sin(0.3)
    # Yaw about z_n: the body x axis points at azimuth psi
    np.testing.assert_allclose(Rzyx(0, 0, 0.3), [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-15)
    # Positive pitch raises the nose: body x gets a negative (upward) z_n component
    np.testing.assert_allclose(Rzyx(0, 0.3, 0) @ [1, 0, 0], [c, 0, -s], atol=1e-15)
    # Positive roll lowers the starboard side: body y gets a positive (downward) z_n component
    np.testing.assert_allclose(Rzyx(0.3, 0, 0) @ [0, 1, 0], [0, c, s], atol=1e-15)
    # zyx order: R = Rz(psi) Ry(theta) Rx(phi)
    np.testing.assert_allclose(
        Rzyx(0.1, 0.2, 0.3), Rzyx(0, 0, 0.3) @ Rzyx(0, 0.2, 0) @ Rzyx(0.1, 0, 0), atol=1e-15
    )


@given(vec3, vec3)
def test_skew_is_cross_product(a, b):
    S = skew(a)
    np.testing.assert_allclose(S @ b, np.cross(a, b), atol=1e-12)
    np.testing.assert_array_equal(S, -S.T)


@given(angle, pitch, angle, vec3)
def test_Tzyx_consistent_with_Rzyx(phi, theta, psi, omega):
    """Theta_dot = T(Theta) omega must give R_dot = R S(omega) (Fossen 2011 eq. 2.28)."""
    omega = omega / 10.0  # rad/s, moderate rates
    Theta = np.array([phi, theta, psi])
    Theta_dot = Tzyx(phi, theta) @ omega
    dt = 1e-6
    R_plus = Rzyx(*(Theta + dt * Theta_dot))
    R_minus = Rzyx(*(Theta - dt * Theta_dot))
    R_dot_fd = (R_plus - R_minus) / (2 * dt)
    R_dot = Rzyx(phi, theta, psi) @ skew(omega)
    tol = 1e-7 * (1.0 + np.abs(Theta_dot).max())
    np.testing.assert_allclose(R_dot_fd, R_dot, atol=tol)


def test_Tzyx_identity_at_level_attitude():
    np.testing.assert_allclose(Tzyx(0.0, 0.0), np.eye(3), atol=1e-15)


@given(st.floats(-1e4, 1e4, allow_nan=False))
@example(math.pi)
@example(-math.pi)
@example(3 * math.pi)
def test_ssa_range_and_equivalence(a):
    w = ssa(a)
    assert -math.pi <= w < math.pi
    # Same angle modulo 2 pi (tolerance grows with |a| from the float modulo)
    k = (a - w) / (2 * math.pi)
    assert abs(k - round(k)) < 1e-9 * (1 + abs(a))


@given(st.floats(-math.pi + 1e-9, math.pi - 1e-9))
def test_ssa_identity_inside_range(a):
    assert ssa(a) == a or abs(ssa(a) - a) < 1e-15


def test_ssa_just_below_minus_pi_stays_in_range():
    """For a just below -pi, (a + pi) % 2pi rounds to exactly 2pi and ssa returned +pi,
    outside the documented [-pi, pi). Either -pi or the float just below +pi is acceptable."""
    a = float(np.nextafter(-math.pi, -10.0))
    w = ssa(a)
    assert -math.pi <= w < math.pi
    assert abs(w - a) < 1e-12 or abs(abs(w - a) - 2 * math.pi) < 1e-12
