"""dynamics.py: 6-DOF equations of motion, matrix form, RK4 and the batched kernel (spec §1)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from auv3d.vehicle import dynamics as dy
from auv3d.vehicle.parameters import VehicleParams
from auv3d.vehicle.rotations import Rzyx, Tzyx

LO = np.array([-50, -50, -50, -1.0, -1.2, -math.pi, -1.0, -0.5, -0.5, -1.0, -0.5, -0.5])
HI = np.array([50, 50, 50, 1.0, 1.2, math.pi, 2.5, 0.5, 0.5, 1.0, 0.5, 0.5])
FIN = math.radians(30)


def unit_vectors(n: int):
    return arrays(np.float64, n, elements=st.floats(0.0, 1.0))


states = unit_vectors(12).map(lambda s: LO + s * (HI - LO))
inputs = unit_vectors(3).map(
    lambda s: np.array([14.0 * s[0], FIN * (2 * s[1] - 1), FIN * (2 * s[2] - 1)])
)
currents = unit_vectors(3).map(lambda s: 2.0 * s - 1.0)
nus = unit_vectors(6).map(lambda s: LO[6:] + s * (HI[6:] - LO[6:]))


def wrap_diff(a, b):
    """a - b with the Euler angles compared modulo 2 pi."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d[..., 3:6] = (d[..., 3:6] + np.pi) % (2 * np.pi) - np.pi
    return d


def simulate(x, tau, steps, h=0.1, params=None, v_c_n=(0.0, 0.0, 0.0)):
    x = np.asarray(x, dtype=float)
    for _ in range(steps):
        x = dy.rk4_step(x, tau, v_c_n, h=h, params=params)
    return x


# ------------------------------------------------------------------------------------------
# Matrix form
# ------------------------------------------------------------------------------------------


@given(states, inputs, currents)
def test_kernel_equals_textbook_matrix_form(x, tau, v_c_n):
    """nu_dot = M^-1 (B tau - C nu - D nu - g), eta_dot = J(eta) (nu + [R^T v_c, 0])."""
    p = VehicleParams()
    eta, nu = x[:6], x[6:]
    M = p.mass_matrix()
    rhs = (
        dy.control_forces(nu, tau, p)
        - dy.coriolis_matrix(nu, p) @ nu
        - dy.damping_matrix(nu, p) @ nu
        - dy.restoring_forces(eta, p)
    )
    nu_dot = np.linalg.solve(M, rhs)
    nu_c = np.concatenate([Rzyx(*eta[3:]).T @ v_c_n, np.zeros(3)])
    eta_dot = dy.J(eta) @ (nu + nu_c)
    xdot = dy.state_derivative(x, tau, v_c_n, p)
    np.testing.assert_allclose(xdot[:6], eta_dot, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(xdot[6:], nu_dot, rtol=1e-9, atol=1e-9)


@given(nus)
def test_coriolis_skew_symmetric(nu):
    C = dy.coriolis_matrix(nu)
    np.testing.assert_allclose(C, -C.T, atol=1e-12)
    assert abs(nu @ C @ nu) < 1e-10


@given(nus)
def test_damping_is_dissipative(nu):
    """-D(nu) nu removes energy: nu^T D(nu) nu > 0 for nu != 0 (sign convention of spec §1)."""
    D = dy.damping_matrix(nu)
    assert nu @ D @ nu >= 0.0
    if np.linalg.norm(nu) > 1e-3:
        assert nu @ D @ nu > 0.0


def test_J_blocks():
    eta = np.array([1.0, 2.0, 3.0, 0.1, -0.2, 2.5])
    Jm = dy.J(eta)
    np.testing.assert_array_equal(Jm[:3, :3], Rzyx(0.1, -0.2, 2.5))
    np.testing.assert_array_equal(Jm[3:, 3:], Tzyx(0.1, -0.2))
    assert not Jm[:3, 3:].any() and not Jm[3:, :3].any()


def test_restoring_forces_sign():
    p = VehicleParams()
    g = dy.restoring_forces(np.array([0, 0, 0, 0.2, 0.1, 0.0]), p)
    z_G_W = p.r_G[2] * p.W
    assert g[3] == pytest.approx(z_G_W * math.cos(0.1) * math.sin(0.2))  # positive: restores roll
    assert g[4] == pytest.approx(z_G_W * math.sin(0.1))
    assert g[2] == pytest.approx(p.net_buoyancy * math.cos(0.1) * math.cos(0.2))  # buoyancy up


def test_control_forces_grow_with_speed_squared():
    tau = np.array([5.0, 0.2, -0.1])
    f1 = dy.control_forces(np.array([1.0, 0, 0, 0, 0, 0]), tau)
    f2 = dy.control_forces(np.array([2.0, 0, 0, 0, 0, 0]), tau)
    assert f1[0] == f2[0] == 5.0 and f1[3] == 0.0
    np.testing.assert_allclose(f2[1:], 4.0 * f1[1:])


# ------------------------------------------------------------------------------------------
# Physical behaviour
# ------------------------------------------------------------------------------------------


@given(unit_vectors(4))
@settings(max_examples=30)
def test_rest_with_neutral_buoyancy_is_equilibrium(s):
    p = VehicleParams(net_buoyancy=0.0)
    x0 = np.zeros(12)
    x0[:3] = 100.0 * (s[:3] - 0.5)
    x0[5] = math.pi * (2 * s[3] - 1)
    np.testing.assert_allclose(dy.state_derivative(x0, [0, 0, 0], params=p), 0.0, atol=1e-14)
    x = simulate(x0, [0, 0, 0], 500, params=p)
    np.testing.assert_allclose(wrap_diff(x, x0), 0.0, atol=1e-12)


def test_full_thrust_steady_surge_and_nose_down_trim():
    x = simulate(np.zeros(12), [14.0, 0.0, 0.0], 1500)
    u, theta = x[6], x[4]
    assert 1.9 < u < 2.0 and u == pytest.approx(1.96, abs=0.01)
    assert math.radians(-10) < theta < math.radians(-1)  # small nose-down trim
    xdot = dy.state_derivative(x, [14.0, 0.0, 0.0])
    np.testing.assert_allclose(xdot[6:], 0.0, atol=1e-6)  # settled
    assert abs(x[1]) < 1e-9 and abs(x[3]) < 1e-9  # stays in the vertical plane, no roll


def test_full_thrust_neutral_speed_matches_surge_balance(neutral):
    """Without buoyancy there is no trim: T = -X_u u - X_uu u^2 gives u = 1.9665 m/s."""
    u_ss = (-2.4 + math.sqrt(2.4**2 + 4 * 2.4 * 14.0)) / (2 * 2.4)
    x = simulate(np.zeros(12), [14.0, 0.0, 0.0], 1500, params=neutral)
    assert x[6] == pytest.approx(u_ss, abs=1e-6)
    assert abs(x[4]) < 1e-6 and abs(x[8]) < 1e-6  # level, no heave at steady state


def test_zero_thrust_positive_buoyancy_rises():
    x = np.zeros(12)
    zs = []
    for _ in range(30):
        x = simulate(x, [0.0, 0.0, 0.0], 10)
        zs.append(x[2])
    assert zs[-1] < -0.5  # rose more than half a metre in 30 s
    assert np.all(np.diff(zs) < 0)  # and keeps rising


def test_roll_and_pitch_return_to_level(neutral):
    x0 = np.zeros(12)
    x0[3], x0[4], x0[9], x0[10] = 0.5, 0.3, 0.5, -0.2
    # The restoring moment from z_G acts against the tilt
    xdot = dy.state_derivative(np.r_[np.zeros(3), 0.5, 0.3, np.zeros(7)], [0, 0, 0], params=neutral)
    assert xdot[9] < 0 and xdot[10] < 0
    x = simulate(x0, [0, 0, 0], 600, params=neutral)
    assert abs(x[3]) < 1e-3 and abs(x[4]) < 1e-2
    assert np.abs(x[9:12]).max() < 1e-3


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_rudder_turns_to_port(sign, neutral):
    """Positive rudder yaws to port (r < 0), negative to starboard (documented in dynamics.py)."""
    x0 = np.zeros(12)
    x0[6] = 1.5
    x = simulate(x0, [14.0, sign * 0.3, 0.0], 20, params=neutral)
    assert sign * x[11] < -0.1
    assert sign * x[5] < -0.1
    assert sign * x[1] < 0  # drifted to port (west) for positive rudder


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_elevator_pitches_nose_down(sign, neutral):
    """Positive elevator pitches the nose down (q < 0) and the vehicle dives."""
    x0 = np.zeros(12)
    x0[6] = 1.5
    x = simulate(x0, [14.0, 0.0, sign * 0.3], 20, params=neutral)
    assert sign * x[10] < -0.1
    assert sign * x[4] < -0.1
    x = simulate(x, [14.0, 0.0, sign * 0.3], 30, params=neutral)
    assert sign * x[2] > 0.5  # dived (z down) for positive elevator


def test_rest_relative_to_water_drifts_with_current(neutral):
    v_c = np.array([0.3, -0.4, 0.1])
    x0 = np.zeros(12)
    x0[5] = 1.0
    xdot = dy.state_derivative(x0, [0, 0, 0], v_c, neutral)
    np.testing.assert_allclose(xdot[:3], v_c, atol=1e-15)
    np.testing.assert_allclose(xdot[3:], 0.0, atol=1e-15)
    x = simulate(x0, [0, 0, 0], 100, params=neutral, v_c_n=v_c)
    np.testing.assert_allclose(x[:3], 10.0 * v_c, atol=1e-9)


@given(unit_vectors(9))
@settings(max_examples=40)
def test_energy_non_increasing_without_input(s):
    """E = 1/2 nu^T M nu + W z_G (1 - cos phi cos theta) decays along RK4 with tau = 0."""
    p = VehicleParams(net_buoyancy=0.0)
    M = p.mass_matrix()
    Wz = p.W * p.r_G[2]

    def energy(x):
        return 0.5 * x[6:] @ M @ x[6:] + Wz * (1 - math.cos(x[3]) * math.cos(x[4]))

    x = np.zeros(12)
    x[3:5] = 2.0 * s[:2] - 1.0  # roll, pitch within +-1 rad
    x[6:] = (2.0 * s[3:] - 1.0) * [2.0, 0.5, 0.5, 1.0, 0.5, 0.5]
    E = [energy(x)]
    for _ in range(150):
        x = dy.rk4_step(x, [0.0, 0.0, 0.0], h=0.1, params=p)
        E.append(energy(x))
    E = np.array(E)
    assert np.all(np.diff(E) <= 1e-12 * (1.0 + E[0]))
    if E[0] > 1e-3:
        assert E[-1] < 0.5 * E[0]  # and it really dissipates


# ------------------------------------------------------------------------------------------
# Integration
# ------------------------------------------------------------------------------------------


@given(states, inputs, currents)
@settings(max_examples=50)
def test_rk4_step_is_classical_rk4(x, tau, v_c):
    """Each stage at its own state (spec §10.1): matches RK4 written from state_derivative."""
    h = 0.1

    def f(y):
        return dy.state_derivative(y, tau, v_c)

    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    expected = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    out = dy.rk4_step(x, tau, v_c, h=h)
    np.testing.assert_allclose(wrap_diff(out, expected), 0.0, atol=1e-12)
    assert np.all((-math.pi <= out[3:6]) & (out[3:6] < math.pi))


def test_rk4_is_not_forward_euler():
    x = np.zeros(12)
    x[6], x[10] = 1.0, 0.3
    euler = x + 0.1 * dy.state_derivative(x, [14, 0.2, 0.2])
    assert np.abs(dy.rk4_step(x, [14, 0.2, 0.2]) - euler).max() > 1e-4


def test_rk4_wraps_angles():
    x = np.zeros(12)
    x[5], x[11] = math.pi - 0.01, 0.5
    out = dy.rk4_step(x, [0, 0, 0], h=0.1)
    assert -math.pi <= out[5] < -math.pi + 0.1  # wrapped from just above +pi
    assert out[5] + 2 * math.pi - x[5] > 0.02  # the yaw advanced by r h (damped)


def test_rk4_fourth_order_convergence():
    """Global error ~ h^4: halving h divides the error by ~16.

    The quadratic damping |v| v terms are not smooth where a velocity crosses zero, which
    would spoil the order; they are switched off (all except X_uu, surge stays positive)."""
    smooth = VehicleParams(
        Y_vv=0.0, Y_rr=0.0, Z_ww=0.0, Z_qq=0.0, K_pp=0.0, M_ww=0.0, M_qq=0.0, N_vv=0.0, N_rr=0.0
    )
    x0 = np.array([0, 0, 0, 0.2, -0.1, -3.0, 1.5, 0.1, -0.1, 0.3, 0.1, 0.2])
    tau, v_c, T = [12.0, 0.2, -0.15], [0.2, -0.1, 0.05], 2.0

    def run(h):
        x0_ = x0.copy()
        steps = round(T / h)
        for _ in range(steps):
            x0_ = dy.rk4_step(x0_, tau, v_c, h=h, params=smooth)
        assert x0_[6] > 0.5
        return x0_

    ref = run(0.00125)
    assert ref[5] > 0  # the yaw turned to port through -pi and was wrapped on the way
    errors = [np.abs(wrap_diff(run(h), ref)).max() for h in (0.05, 0.025, 0.0125)]
    ratios = errors[0] / errors[1], errors[1] / errors[2]
    assert errors[0] > 1e-9  # measurable, not round-off
    for r in ratios:
        assert 12.0 < r < 20.0, (errors, ratios)


@given(st.integers(1, 12), st.integers(0, 2**32 - 1))
@settings(max_examples=30)
def test_rk4_batch_equals_single_vehicle(N, seed):
    rng = np.random.default_rng(seed)
    x = LO + rng.random((N, 12)) * (HI - LO)
    tau = np.column_stack([14 * rng.random(N), FIN * rng.uniform(-1, 1, (N, 2))])
    v_c = rng.uniform(-1, 1, (N, 3))
    model = dy.VehicleModel.of(None)
    out = np.empty((N, 12))
    finite = np.zeros(N, dtype=np.bool_)
    dy.rk4_batch(x, tau, v_c, 0.1, model.coef, model.M_inv, np.empty((N, 5, 12)), out, finite)
    expected = np.array([dy.rk4_step(x[n], tau[n], v_c[n], h=0.1) for n in range(N)])
    np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-12)
    assert finite.all()
    # In place (out is x) gives the same
    x_inplace = x.copy()
    dy.rk4_batch(x_inplace, tau, v_c, 0.1, model.coef, model.M_inv, np.empty((N, 5, 12)),
                 x_inplace, finite)  # fmt: skip
    np.testing.assert_array_equal(x_inplace, out)


def test_rk4_batch_flags_only_the_diverging_vehicle():
    model = dy.VehicleModel.of(None)
    x = np.zeros((3, 12))
    x[:, 6] = 1.0
    x[1, 6] = 1e160  # u^2 overflows
    out = np.empty((3, 12))
    finite = np.ones(3, dtype=np.bool_)
    dy.rk4_batch(x, np.zeros((3, 3)), np.zeros((3, 3)), 0.1, model.coef, model.M_inv,
                 np.empty((3, 5, 12)), out, finite)  # fmt: skip
    assert finite.tolist() == [True, False, True]
    assert np.isfinite(out[[0, 2]]).all()


# ------------------------------------------------------------------------------------------
# Bad input
# ------------------------------------------------------------------------------------------

GOOD_X, GOOD_TAU, GOOD_VC = np.zeros(12), np.zeros(3), np.zeros(3)


@pytest.mark.parametrize(
    ("x", "tau", "v_c", "match"),
    [
        (np.zeros(11), GOOD_TAU, GOOD_VC, "x must have shape"),
        (np.zeros((12, 1)), GOOD_TAU, GOOD_VC, "x must have shape"),
        (GOOD_X, np.zeros(2), GOOD_VC, "tau must have shape"),
        (GOOD_X, GOOD_TAU, np.zeros(4), "v_c_n must have shape"),
        (np.r_[np.zeros(11), np.nan], GOOD_TAU, GOOD_VC, "x contains NaN or inf"),
        (np.r_[np.inf, np.zeros(11)], GOOD_TAU, GOOD_VC, "x contains NaN or inf"),
        (GOOD_X, np.array([np.inf, 0, 0]), GOOD_VC, "tau contains NaN or inf"),
        (GOOD_X, GOOD_TAU, np.array([0, np.nan, 0]), "v_c_n contains NaN or inf"),
    ],
)
def test_bad_input_raises(x, tau, v_c, match):
    with pytest.raises(ValueError, match=match):
        dy.state_derivative(x, tau, v_c)
    with pytest.raises(ValueError, match=match):
        dy.rk4_step(x, tau, v_c)


@pytest.mark.parametrize("h", [0.0, -0.1, float("nan"), float("inf")])
def test_bad_step_raises(h):
    with pytest.raises(ValueError, match="step h"):
        dy.rk4_step(GOOD_X, GOOD_TAU, GOOD_VC, h=h)


def test_non_finite_step_raises():
    x = np.zeros(12)
    x[6] = 1e160  # finite input, but u^2 overflows inside the step
    with pytest.raises(dy.NonFiniteStateError, match="non-finite"):
        dy.rk4_step(x, GOOD_TAU, GOOD_VC)
    assert issubclass(dy.NonFiniteStateError, FloatingPointError)


def test_inputs_not_mutated():
    x = np.array([1.0, 2, 3, 0.1, 0.2, 0.3, 1.5, 0.1, 0.1, 0.1, 0.1, 0.1])
    tau = np.array([10.0, 0.1, 0.1])
    x_copy, tau_copy = x.copy(), tau.copy()
    dy.rk4_step(x, tau)
    dy.state_derivative(x, tau)
    np.testing.assert_array_equal(x, x_copy)
    np.testing.assert_array_equal(tau, tau_copy)
