"""The batched simulation core: N vehicles, each with its own path and current.

One step of every vehicle, in one compiled parallel loop (model §1-§3):

1. fin servos: delta <- (1 - a) delta + a clip(delta_cmd)                 (actuators.fin_lowpass)
2. thrust from the PI surge-speed controller                               (actuators.speed_pi)
3. RK4 over h with tau = [T, delta_r, delta_s] and the current held         (dynamics.rk4_scaled)
4. current speed: Gauss-Markov step with caller-drawn noise                 (current)
5. warm-started closest point and LOS guidance                             (guidance.track_batch)

This is the only simulator: the Gymnasium environment is this core with N = 1, and the
autopilot, evaluation and training all drive it. No gymnasium or torch import here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from auv3d.common.threads import launch_lock
from auv3d.sim import guidance as gd
from auv3d.vehicle.actuators import SpeedController, fin_filter_gain, fin_lowpass, speed_pi
from auv3d.vehicle.current import CurrentParams, current_velocity_ned, gauss_markov_step
from auv3d.vehicle.dynamics import STATE_DIM, VehicleModel, ned_velocity, rk4_scaled
from auv3d.vehicle.parameters import VehicleParams
from auv3d.world.path import SEARCH_AHEAD, SEARCH_BACK, SEARCH_SPACING, PathBatch, QPMIPath

__all__ = ["Simulator", "VehicleConsts", "VehicleState", "vehicle_step"]


class VehicleConsts(NamedTuple):
    """Scalar constants of `vehicle_step` (any NamedTuple with these fields will do)."""

    h: float  # step [s]
    a_fin: float  # fin low-pass gain h / (T_f + h)
    fin_max: float  # fin limit [rad]
    thrust_max: float  # [N]
    u_d: float  # cruise speed [m/s]
    K_p: float  # speed PI gains
    K_i: float
    e_scale: float  # speed-error normalisation [m/s]


class VehicleState(NamedTuple):
    """The simulator's per-vehicle arrays, (N, ...), updated in place by the kernels."""

    x: np.ndarray
    """(N, 12) state [eta, nu_r]: NED position [m], Euler angles [rad], velocities relative to
    the water [m/s], rates [rad/s]."""
    fins: np.ndarray
    """(N, 2) actual rudder and elevator angles [rad]."""
    integral: np.ndarray
    """(N,) speed-PI integrator."""
    tau: np.ndarray
    """(N, 3) last control input [T N, delta_r rad, delta_s rad]."""
    V_c: np.ndarray
    """(N,) current speed [m/s]."""
    current: np.ndarray
    """(N, 6) current process [mu, sigma, V_min, V_max, alpha, beta]."""
    v_c_n: np.ndarray
    """(N, 3) current velocity in NED [m/s]."""
    v_n: np.ndarray
    """(N, 3) NED velocity over ground [m/s]."""
    finite: np.ndarray
    """(N,) bool: False once the vehicle has diverged."""
    track: np.ndarray
    """(N, 10) guidance, columns `guidance.TRACK_FIELDS`."""
    work: np.ndarray
    """(N, 5, 12) RK4 scratch."""
    scales: np.ndarray
    """(N, 4) model scale factors [inertia, damping, fin lift, thrust] (domain randomisation,
    `auv3d.vehicle.randomization`; ones: the nominal vehicle, bit for bit)."""


@njit(cache=True)
def vehicle_step(n, s, fin_cmd, xi_n, c, k, M_inv):
    """Steps 1-4 of the module docstring for vehicle n of the `VehicleState` s (in place).

    fin_cmd (N, 2) commanded fins [rad]; xi_n its standard-normal draw for the current speed;
    c the `VehicleConsts`; k, M_inv the `VehicleModel`'s coefficients and inverse mass matrix
    (two arguments, not one struct: numba's parallel loops take no tuple nested in a tuple)."""
    x, fins = s.x, s.fins
    # 1-2: actuators (fins first-order, thrust from the PI speed loop)
    fins[n, 0] = fin_lowpass(fins[n, 0], fin_cmd[n, 0], c.a_fin, c.fin_max)
    fins[n, 1] = fin_lowpass(fins[n, 1], fin_cmd[n, 1], c.a_fin, c.fin_max)
    frac, s.integral[n] = speed_pi(x[n, 6], s.integral[n], c.u_d, c.K_p, c.K_i, c.e_scale, c.h)
    sc = s.scales[n]
    s.tau[n, 0] = frac * c.thrust_max * sc[3]
    s.tau[n, 1] = fins[n, 0]
    s.tau[n, 2] = fins[n, 1]
    # 3: dynamics
    s.finite[n] = rk4_scaled(x[n], s.tau[n], s.v_c_n[n], c.h, k, M_inv, sc[0], sc[1], sc[2],
                             s.work[n], x[n])  # fmt: skip
    # 4: current speed for the next step; current = [mu, sigma, V_min, V_max, alpha, beta]
    cur = s.current[n]
    s.V_c[n] = gauss_markov_step(s.V_c[n], xi_n, cur[0], cur[1], c.h, cur[2], cur[3])
    ca, sa, cb, sb = math.cos(cur[4]), math.sin(cur[4]), math.cos(cur[5]), math.sin(cur[5])
    v_c_n = s.v_c_n
    v_c_n[n, 0] = s.V_c[n] * ca * cb
    v_c_n[n, 1] = s.V_c[n] * sb
    v_c_n[n, 2] = s.V_c[n] * sa * cb
    vx, vy, vz = ned_velocity(x[n], v_c_n[n])
    s.v_n[n, 0], s.v_n[n, 1], s.v_n[n, 2] = vx, vy, vz


@njit(cache=True, parallel=True)
def _step_kernel(s, fin_cmd, xi, c, k, M_inv):
    for n in prange(s.x.shape[0]):
        vehicle_step(n, s, fin_cmd, xi[n], c, k, M_inv)


class Simulator:
    """N AUVs stepped together. Arrays are public, (N, ...) and updated in place.

    Attributes: ``x`` (N, 12) state [eta, nu_r]; ``fins`` (N, 2) actual rudder/elevator [rad];
    ``tau`` (N, 3) last [T N, delta_r, delta_s]; ``v_c_n`` (N, 3) current [m/s]; ``v_n`` (N, 3)
    NED velocity [m/s]; ``track`` (N, 10) guidance, columns `guidance.TRACK_FIELDS`;
    ``finite`` (N,) False where the last step produced NaN/inf (the vehicle diverged).
    """

    def __init__(
        self,
        paths: Sequence[QPMIPath],
        vehicle: VehicleParams | None = None,
        speed: SpeedController | None = None,
        h: float = 0.1,
        lookahead: float = gd.LOOKAHEAD,
    ) -> None:
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"step h must be positive and finite, got {h}")
        if not (math.isfinite(lookahead) and lookahead > 0):
            raise ValueError(f"lookahead must be positive and finite, got {lookahead}")
        self.model = VehicleModel.of(vehicle)
        self.speed = speed or SpeedController()
        self.h = float(h)
        self.lookahead = float(lookahead)
        self.paths = PathBatch(paths)
        N = self.num = len(paths)
        self.a_fin = fin_filter_gain(self.h, self.model.params.T_f)
        p, sp = self.model.params, self.speed
        self.consts = VehicleConsts(self.h, self.a_fin, p.fin_max, p.thrust_max, sp.u_d, sp.K_p,
                                    sp.K_i, sp.error_scale)  # fmt: skip
        self.x = np.zeros((N, STATE_DIM))
        self.fins = np.zeros((N, 2))
        self.integral = np.zeros(N)
        self.tau = np.zeros((N, 3))
        self.V_c = np.zeros(N)
        self.current = np.zeros((N, 6))  # mu, sigma, V_min, V_max, alpha, beta
        self.v_c_n = np.zeros((N, 3))
        self.v_n = np.zeros((N, 3))
        self.track = np.zeros((N, len(gd.TRACK_FIELDS)))
        self.finite = np.ones(N, dtype=np.bool_)
        self._work = np.zeros((N, 5, STATE_DIM))
        self.scales = np.ones((N, 4))  # per-vehicle model scales (domain randomisation)
        self.state = VehicleState(self.x, self.fins, self.integral, self.tau, self.V_c,
                                  self.current, self.v_c_n, self.v_n, self.finite, self.track,
                                  self._work, self.scales)  # fmt: skip
        self.guidance = gd.GuidanceConsts(SEARCH_BACK, SEARCH_AHEAD, SEARCH_SPACING,
                                          self.lookahead)  # fmt: skip
        self._zeros = np.zeros(N)

    # ----------------------------------------------------------------------------------------
    def reset(
        self,
        i: int,
        x0,
        path: QPMIPath | None = None,
        current: tuple[float, float, float] = (0.0, 0.0, 0.0),
        current_params: CurrentParams | None = None,
    ) -> None:
        """Start vehicle i from state x0 (12,) on `path` (default: keep its path) with current
        (V0 [m/s], alpha [rad], beta [rad]); a constant current unless `current_params`."""
        x0 = np.asarray(x0, dtype=np.float64)
        if x0.shape != (STATE_DIM,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"x0 must be a finite ({STATE_DIM},) state, got {x0!r}")
        if path is not None:
            self.paths.set(i, path)
        V0, alpha, beta = (float(c) for c in current)
        cp = current_params or CurrentParams(mu=0.0, V_min=V0, V_max=V0, sigma=0.0)
        self.x[i] = x0
        self.fins[i] = 0.0
        self.integral[i] = 0.0
        self.tau[i] = 0.0
        self.V_c[i] = V0
        self.current[i] = (cp.mu, cp.sigma, cp.V_min, cp.V_max, alpha, beta)
        self.v_c_n[i] = current_velocity_ned(V0, alpha, beta)
        self.v_n[i] = ned_velocity(self.x[i], self.v_c_n[i])
        self.finite[i] = True
        self._locate(i)

    def _locate(self, i: int) -> None:
        """Vehicle i's guidance after a reset or a new path: a global closest-point search
        (the vehicle may be anywhere along it), warm-started from then on."""
        self.track[i, gd.U] = self.paths.paths[i].closest(self.x[i, :3])
        gd.track_one(i, self.paths.arrays, self.x, self.v_n, self.guidance, self.track)

    def set_path(self, i: int, path: QPMIPath) -> None:
        """Vehicle i follows `path` from now on (its state unchanged): a global closest-point
        search, then its guidance on the new path."""
        self.paths.set(i, path)
        self._locate(i)

    def _track(self) -> None:
        with launch_lock:  # a parallel kernel (common/threads.py)
            gd.track_batch(self.paths.arrays, self.x, self.v_n, self.guidance, self.track)

    def step(self, fin_cmd: np.ndarray, xi: np.ndarray | None = None) -> None:
        """Advance every vehicle by h. fin_cmd (N, 2): commanded rudder and elevator [rad]
        (clipped to the fin limit); xi (N,): standard-normal draws for the current speed."""
        cmd = np.ascontiguousarray(fin_cmd, dtype=np.float64)
        with launch_lock:  # a parallel kernel (common/threads.py)
            _step_kernel(self.state, cmd, self._zeros if xi is None else xi, self.consts,
                         self.model.coef, self.model.M_inv)  # fmt: skip
        self._track()

    def tracking(self, i: int) -> gd.Guidance:
        """Guidance quantities of vehicle i as a named tuple."""
        return gd.Guidance(*self.track[i, : gd.DIST_END])
