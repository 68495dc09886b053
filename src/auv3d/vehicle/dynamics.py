"""6-DOF equations of motion and their fixed-step RK4 integration.

    M nu_r_dot + C(nu_r) nu_r + D(nu_r) nu_r + g(eta) = B(nu_r) tau      (Fossen 2011 eq. 10.2)
    eta_dot = J(eta) (nu_r + nu_c)                                       (Fossen 2011 eq. 2.53)

State per vehicle ``x = [x, y, z, phi, theta, psi, u, v, w, p, q, r]`` = [eta, nu_r], with nu_r the
velocity relative to the water. The current is irrotational and given in NED, v_c^n; its body
components v_c^b = R^T v_c^n follow the attitude of each RK stage. Because C_RB uses the
parametrisation that is independent of linear velocity, the kinetics hold for nu_r as written
(Fossen 2011 Property 8.1), and the position rate is R (v_r + v_c^b) = R v_r + v_c^n.

Two layers:

* compiled scalar kernels (`derivative_kernel`, `rk4_kernel`, `rk4_batch`) that the batched
  simulator calls; no allocation on the hot path;
* the public single-vehicle contract `state_derivative` and `rk4_step`, thin checked wrappers
  around the same kernels, and the textbook matrices (`coriolis_matrix`, `damping_matrix`,
  `restoring_forces`, `control_forces`, `J`) for inspection and tests.

tau = [thrust T [N], rudder delta_r [rad], elevator delta_s [rad]]. Sign conventions (from the
control derivatives of model §1, fins aft of CO): a positive rudder angle yaws the vehicle to
port (r < 0); a positive elevator angle pitches the nose down (q < 0), so the vehicle dives.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit, prange

from auv3d.vehicle.parameters import Coefficients, VehicleParams
from auv3d.vehicle.rotations import Rzyx, Tzyx, rzyx_entries, skew, ssa

__all__ = [
    "NonFiniteStateError",
    "VehicleModel",
    "J",
    "control_forces",
    "coriolis_matrix",
    "damping_matrix",
    "restoring_forces",
    "rk4_batch",
    "rk4_kernel",
    "rk4_step",
    "state_derivative",
    "derivative_kernel",
    "derivative_scaled",
    "rk4_scaled",
]

STATE_DIM = 12


class NonFiniteStateError(FloatingPointError):
    """The integrated state became NaN or infinite."""


class VehicleModel:
    """A parameter set with its derived constants (coefficients and M^-1), computed once."""

    def __init__(self, params: VehicleParams | None = None) -> None:
        self.params = params or VehicleParams()
        self.coef: Coefficients = self.params.coefficients()
        self.M = self.params.mass_matrix()
        self.M_inv = np.ascontiguousarray(np.linalg.inv(self.M))

    @staticmethod
    @lru_cache(maxsize=32)
    def of(params: VehicleParams | None = None) -> VehicleModel:
        """Cached model for a (hashable, frozen) parameter set."""
        return VehicleModel(params)


# --------------------------------------------------------------------------------------------
# Compiled kernels
# --------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, inline="always")
def ned_velocity(x, v_c_n):
    """p_dot = R_b^n(Theta) v_r + v_c^n [m/s] as a 3-tuple (the kinematics' first row)."""
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = rzyx_entries(x[3], x[4], x[5])
    u, v, w = x[6], x[7], x[8]
    return (
        R00 * u + R01 * v + R02 * w + v_c_n[0],
        R10 * u + R11 * v + R12 * w + v_c_n[1],
        R20 * u + R21 * v + R22 * w + v_c_n[2],
    )


@njit(cache=True)
def derivative_kernel(x, tau, v_c_n, k, M_inv, out):
    """Write dx/dt of one vehicle into ``out`` (12,). Scalar form of the module equations."""
    derivative_scaled(x, tau, v_c_n, k, M_inv, 1.0, 1.0, 1.0, out)


@njit(cache=True)
def derivative_scaled(x, tau, v_c_n, k, M_inv, s_m, s_d, s_f, out):
    """`derivative_kernel` of a vehicle whose model is scaled (domain randomisation,
    `auv3d.vehicle.randomization`): inertia (rigid-body and added mass, so M and C) by s_m,
    hydrodynamic damping D by s_d, fin lift by s_f; weight and buoyancy are kept. Each factor
    multiplies its term once (and M^-1 is divided by s_m), so all-ones give the unscaled
    bits: x * 1.0 and x / 1.0 are exact."""
    phi, theta = x[3], x[4]
    u, v, w, p, q, r = x[6], x[7], x[8], x[9], x[10], x[11]
    T, delta_r, delta_s = tau[0], tau[1], tau[2]

    # Rigid-body Coriolis, independent of linear velocity (Fossen 2011 eq. 3.57):
    # C_RB nu = [m w x v - m w x (r_G x w),  m r_G x (w x v) - (I_b w) x w]
    m = k.m
    wv0, wv1, wv2 = _cross(p, q, r, u, v, w)
    rw0, rw1, rw2 = _cross(k.x_G, k.y_G, k.z_G, p, q, r)
    wrw0, wrw1, wrw2 = _cross(p, q, r, rw0, rw1, rw2)
    rwv0, rwv1, rwv2 = _cross(k.x_G, k.y_G, k.z_G, wv0, wv1, wv2)
    Ibw0 = k.Ib_xx * p + k.Ib_xy * q + k.Ib_xz * r
    Ibw1 = k.Ib_yx * p + k.Ib_yy * q + k.Ib_yz * r
    Ibw2 = k.Ib_zx * p + k.Ib_zy * q + k.Ib_zz * r
    Iww0, Iww1, Iww2 = _cross(Ibw0, Ibw1, Ibw2, p, q, r)
    # Added-mass Coriolis (Fossen 2011 eq. 6.43, diagonal M_A):
    # C_A nu = [-(A11 v) x w,  -(A11 v) x v - (A22 w) x w]
    Av0, Av1, Av2 = k.A_u * u, k.A_v * v, k.A_w * w
    Aw0, Aw1, Aw2 = k.A_p * p, k.A_q * q, k.A_r * r
    Avw0, Avw1, Avw2 = _cross(Av0, Av1, Av2, p, q, r)
    Avv0, Avv1, Avv2 = _cross(Av0, Av1, Av2, u, v, w)
    Aww0, Aww1, Aww2 = _cross(Aw0, Aw1, Aw2, p, q, r)
    Cnu0 = m * (wv0 - wrw0) - Avw0
    Cnu1 = m * (wv1 - wrw1) - Avw1
    Cnu2 = m * (wv2 - wrw2) - Avw2
    Cnu3 = m * rwv0 - Iww0 - Avv0 - Aww0
    Cnu4 = m * rwv1 - Iww1 - Avv1 - Aww1
    Cnu5 = m * rwv2 - Iww2 - Avv2 - Aww2

    # Hydrodynamic damping and lift forces, -D(nu) nu (model §1)
    au = abs(u)
    X_D = k.X_u * u + k.X_uu * au * u
    Y_D = (k.Y_v + k.Y_vv * abs(v) + k.Y_uv * au) * v + (k.Y_r + k.Y_rr * abs(r) + k.Y_ur * au) * r
    Z_D = (k.Z_w + k.Z_ww * abs(w) + k.Z_uw * au) * w + (k.Z_q + k.Z_qq * abs(q) + k.Z_uq * au) * q
    K_D = (k.K_p + k.K_pp * abs(p)) * p
    M_D = (k.M_w + k.M_ww * abs(w) + k.M_uw * au) * w + (k.M_q + k.M_qq * abs(q) + k.M_uq * au) * q
    N_D = (k.N_v + k.N_vv * abs(v) + k.N_uv * au) * v + (k.N_r + k.N_rr * abs(r) + k.N_ur * au) * r

    # Restoring forces g(eta), r_B = 0 (Fossen 2011 eq. 4.6)
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    WB = k.W - k.B
    g0 = WB * sth
    g1 = -WB * cth * sphi
    g2 = -WB * cth * cphi
    g3 = (k.z_G * cth * sphi - k.y_G * cth * cphi) * k.W
    g4 = (k.z_G * sth + k.x_G * cth * cphi) * k.W
    g5 = (-k.x_G * cth * sphi - k.y_G * sth) * k.W

    # Control forces B(nu) tau
    uu = u * u
    f0 = T + s_d * X_D - s_m * Cnu0 - g0
    f1 = s_f * k.Y_uudr * uu * delta_r + s_d * Y_D - s_m * Cnu1 - g1
    f2 = s_f * k.Z_uuds * uu * delta_s + s_d * Z_D - s_m * Cnu2 - g2
    f3 = s_d * K_D - s_m * Cnu3 - g3
    f4 = s_f * k.M_uuds * uu * delta_s + s_d * M_D - s_m * Cnu4 - g4
    f5 = s_f * k.N_uudr * uu * delta_r + s_d * N_D - s_m * Cnu5 - g5
    for i in range(6):
        out[6 + i] = (
            M_inv[i, 0] * f0
            + M_inv[i, 1] * f1
            + M_inv[i, 2] * f2
            + M_inv[i, 3] * f3
            + M_inv[i, 4] * f4
            + M_inv[i, 5] * f5
        ) / s_m

    # Kinematics: p_dot = R_b^n v_r + v_c^n, Theta_dot = T(Theta) w (Fossen 2011 eq. 2.40)
    out[0], out[1], out[2] = ned_velocity(x, v_c_n)
    tth = sth / cth
    out[3] = p + sphi * tth * q + cphi * tth * r
    out[4] = cphi * q - sphi * r
    out[5] = (sphi * q + cphi * r) / cth


@njit(cache=True)
def rk4_kernel(x, tau, v_c_n, h, k, M_inv, work, out):
    """One classical RK4 step of length h [s], every stage at its own state (model §10.1 fixed),
    tau and v_c^n held over the step; attitude wrapped with ssa. ``work`` is (5, 12) scratch.
    Returns False if the new state is not finite (``out`` is then left as computed)."""
    return rk4_scaled(x, tau, v_c_n, h, k, M_inv, 1.0, 1.0, 1.0, work, out)


@njit(cache=True)
def rk4_scaled(x, tau, v_c_n, h, k, M_inv, s_m, s_d, s_f, work, out):
    """`rk4_kernel` on `derivative_scaled` (model scales s_m, s_d, s_f; all 1: unscaled)."""
    k1, k2, k3, k4, xs = work[0], work[1], work[2], work[3], work[4]
    derivative_scaled(x, tau, v_c_n, k, M_inv, s_m, s_d, s_f, k1)
    for i in range(STATE_DIM):
        xs[i] = x[i] + 0.5 * h * k1[i]
    derivative_scaled(xs, tau, v_c_n, k, M_inv, s_m, s_d, s_f, k2)
    for i in range(STATE_DIM):
        xs[i] = x[i] + 0.5 * h * k2[i]
    derivative_scaled(xs, tau, v_c_n, k, M_inv, s_m, s_d, s_f, k3)
    for i in range(STATE_DIM):
        xs[i] = x[i] + h * k3[i]
    derivative_scaled(xs, tau, v_c_n, k, M_inv, s_m, s_d, s_f, k4)
    finite = True
    for i in range(STATE_DIM):
        out[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        if not math.isfinite(out[i]):
            finite = False
    for i in range(3, 6):
        out[i] = ssa(out[i])
    return finite


@njit(cache=True, parallel=True)
def rk4_batch(x, tau, v_c_n, h, k, M_inv, work, out, finite):
    """RK4 for N vehicles: x (N, 12), tau (N, 3), v_c_n (N, 3), work (N, 5, 12) -> out (N, 12),
    finite (N,) bool. ``out`` may be ``x`` itself (stages read x before the final write)."""
    for n in prange(x.shape[0]):
        finite[n] = rk4_kernel(x[n], tau[n], v_c_n[n], h, k, M_inv, work[n], out[n])


# --------------------------------------------------------------------------------------------
# Public single-vehicle contract
# --------------------------------------------------------------------------------------------


def _vector(name: str, a, n: int) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf: {arr}")
    return np.ascontiguousarray(arr)


def state_derivative(x, tau, v_c_n=(0.0, 0.0, 0.0), params: VehicleParams | None = None):
    """dx/dt (12,) for state x = [eta, nu_r] (12,), tau = [T N, delta_r rad, delta_s rad] and
    the NED current v_c_n [m/s] (3,). Inputs are used as given (no actuator saturation)."""
    x = _vector("x", x, STATE_DIM)
    tau = _vector("tau", tau, 3)
    v_c_n = _vector("v_c_n", v_c_n, 3)
    model = VehicleModel.of(params)
    out = np.empty(STATE_DIM)
    derivative_kernel(x, tau, v_c_n, model.coef, model.M_inv, out)
    return out


def rk4_step(x, tau, v_c_n=(0.0, 0.0, 0.0), h: float = 0.1, params: VehicleParams | None = None):
    """The state after one RK4 step of h [s]; roll, pitch, yaw wrapped to [-pi, pi).

    Raises `NonFiniteStateError` if the step produces NaN or inf."""
    x = _vector("x", x, STATE_DIM)
    tau = _vector("tau", tau, 3)
    v_c_n = _vector("v_c_n", v_c_n, 3)
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"step h must be a positive finite number, got {h}")
    model = VehicleModel.of(params)
    out = np.empty(STATE_DIM)
    if not rk4_kernel(x, tau, v_c_n, float(h), model.coef, model.M_inv, np.empty((5, 12)), out):
        raise NonFiniteStateError(f"RK4 step from x={x} with tau={tau} gave a non-finite state")
    return out


# --------------------------------------------------------------------------------------------
# Textbook matrix form (NumPy; for inspection, energy arguments and tests)
# --------------------------------------------------------------------------------------------


def J(eta) -> np.ndarray:
    """J(eta) = blkdiag(R_b^n(Theta), T(Theta)) (6, 6). Fossen (2011) eq. 2.40."""
    eta = np.asarray(eta, dtype=float)
    out = np.zeros((6, 6))
    out[:3, :3] = Rzyx(eta[3], eta[4], eta[5])
    out[3:, 3:] = Tzyx(eta[3], eta[4])
    return out


def coriolis_matrix(nu, params: VehicleParams | None = None) -> np.ndarray:
    """C(nu) = C_RB(nu) + C_A(nu) (6, 6), skew-symmetric. Fossen (2011) eqs. 3.57, 6.43."""
    p = params or VehicleParams()
    nu = np.asarray(nu, dtype=float)
    v1, w2 = nu[:3], nu[3:]
    r_G = np.asarray(p.r_G, dtype=float)
    I_b = p.inertia_co()
    A = np.diag(p.added_mass())
    C_RB = np.zeros((6, 6))
    C_RB[:3, :3] = p.m * skew(w2)
    C_RB[:3, 3:] = -p.m * skew(w2) @ skew(r_G)
    C_RB[3:, :3] = p.m * skew(r_G) @ skew(w2)
    C_RB[3:, 3:] = -skew(I_b @ w2)
    C_A = np.zeros((6, 6))
    C_A[:3, 3:] = -skew(A[:3] * v1)
    C_A[3:, :3] = -skew(A[:3] * v1)
    C_A[3:, 3:] = -skew(A[3:] * w2)
    return C_RB + C_A


def damping_matrix(nu, params: VehicleParams | None = None) -> np.ndarray:
    """D(nu) = D_lin + D_quad(|nu|) + |u| L_lift (6, 6), so that damping force = -D(nu) nu."""
    k = (params or VehicleParams()).coefficients()
    u, v, w, p, q, r = np.abs(np.asarray(nu, dtype=float))
    D = np.zeros((6, 6))
    D[0, 0] = k.X_u + k.X_uu * u
    D[1, 1], D[1, 5] = k.Y_v + k.Y_vv * v + k.Y_uv * u, k.Y_r + k.Y_rr * r + k.Y_ur * u
    D[2, 2], D[2, 4] = k.Z_w + k.Z_ww * w + k.Z_uw * u, k.Z_q + k.Z_qq * q + k.Z_uq * u
    D[3, 3] = k.K_p + k.K_pp * p
    D[4, 2], D[4, 4] = k.M_w + k.M_ww * w + k.M_uw * u, k.M_q + k.M_qq * q + k.M_uq * u
    D[5, 1], D[5, 5] = k.N_v + k.N_vv * v + k.N_uv * u, k.N_r + k.N_rr * r + k.N_ur * u
    return -D


def restoring_forces(eta, params: VehicleParams | None = None) -> np.ndarray:
    """g(eta) (6,), centre of buoyancy at CO. Fossen (2011) eq. 4.6."""
    p = params or VehicleParams()
    phi, theta = float(eta[3]), float(eta[4])
    x_G, y_G, z_G = p.r_G
    W, B = p.W, p.B
    cphi, sphi, cth, sth = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    return np.array(
        [
            (W - B) * sth,
            -(W - B) * cth * sphi,
            -(W - B) * cth * cphi,
            (z_G * cth * sphi - y_G * cth * cphi) * W,
            (z_G * sth + x_G * cth * cphi) * W,
            (-x_G * cth * sphi - y_G * sth) * W,
        ]
    )


def control_forces(nu, tau, params: VehicleParams | None = None) -> np.ndarray:
    """B(nu) tau (6,): thrust along x; fin lift grows with u^2 (model §1)."""
    k = (params or VehicleParams()).coefficients()
    u2 = float(nu[0]) ** 2
    T, dr, ds = (float(t) for t in tau)
    return np.array(
        [T, k.Y_uudr * u2 * dr, k.Z_uuds * u2 * ds, 0.0, k.M_uuds * u2 * ds, k.N_uudr * u2 * dr]
    )
