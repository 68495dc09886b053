"""`AUVBatch`: N environments of the paper's task stepped together in one compiled kernel.

Per vehicle and step (model §1-§7), composed from the per-concept kernels:

1. `simulator.vehicle_step`: fins, PI thrust, RK4, current;
2. `guidance.track_one`: warm-started closest point, e, h, chi_err, upsilon_err;
3. moving obstacles advance (`obstacles.advance_obstacles`), then the clearance to the nearest
   obstacle surface (the seabed included);
4. every `sonar.update_period_steps` steps `sonar.scan_kernel`, the pooled closeness image and
   the obstacle-avoidance reward r_oa (held between scans);
5. `reward.reward_terms_one` and `observation.observe_one`, the observation from the measured
   state of `sensors.navigation` (exact by default; with `[sensors] noise > 0` the sensor
   models, dead reckoning and the current filter, the guidance errors from the estimated
   position, the sonar image through `sensors.sonar_noise`). Reward and episode rules read the
   truth; only `RewardConfig.path_on_estimate` makes the path-following terms read the
   estimate's guidance errors instead.

Domain randomisation (`[randomization]`) scales the vehicle model per episode
(`VehicleState.scales`, drawn at `reset_env` after every other draw of the episode).

Termination, truncation, info dictionaries and resets are NumPy / Python on top. Neither
gymnasium nor torch is imported here: `PathColav3dEnv` (Gymnasium, N = 1) and `AUVVecEnv`
(Stable-Baselines3 VecEnv) are thin shells over this class.
"""

from __future__ import annotations

import math
import time
import types
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import get_num_threads, njit, prange

from auv3d.common.threads import launch_lock
from auv3d.envs.action import residual_command
from auv3d.envs.config import MAX_NUM_ENVS, EnvConfig
from auv3d.envs.observation import STATE_NAMES, obs_names, observe_extras_one, observe_one
from auv3d.envs.reward import (
    ARRIVAL,
    CROSS_TRACK,
    REWARD_TERMS,
    TERMINAL,
    cross_track_reward,
    obstacle_reward,
    reward_terms_one,
)
from auv3d.sensors.altimeter import AltimeterArrays, altimeter_one
from auv3d.sensors.counter_rng import episode_keys
from auv3d.sensors.navigation import (
    MEASURED_DIM,
    NavArrays,
    measure_state,
    nav_reset,
    navigate,
    navigate_arrays,
)
from auv3d.sensors.sonar import pool_closeness_kernel, ray_directions, scan_kernel, sector_weights
from auv3d.sensors.sonar_noise import corrupt_scan, floor_filter, persistent_scan
from auv3d.sim import guidance as gd
from auv3d.sim.episode import (
    DIVERGED,
    END_REASONS,
    check_start,
    diverged,
    episode_end,
    is_terminal,
    is_truncation,
)
from auv3d.sim.episode import SUCCESS as REASON_SUCCESS
from auv3d.sim.guidance import track_one_arrays
from auv3d.sim.simulator import Simulator, vehicle_step
from auv3d.vehicle.current import CurrentParams, GaussMarkovCurrent
from auv3d.vehicle.rotations import ssa
from auv3d.world.obstacles import (
    ObstacleBatch,
    advance_obstacles,
    clearance_arrays,
    set_obstacles,
)
from auv3d.world.obstacles import clearance as obstacle_clearance
from auv3d.world.path import QPMIPath, path_eval
from auv3d.world.scenarios import Scenario, ScenarioSource

__all__ = ["AUVBatch", "EnvArrays", "EnvConsts", "SonarArrays"]

XI_CHUNK = 4096  # steps of current noise drawn at a time


class EnvConsts(NamedTuple):
    """The env step's own scalar constants. The vehicle's are `VehicleConsts`, the guidance
    search's `GuidanceConsts` and the episode rules' `EpisodeConsts`: separate arguments, since
    numba's parallel loops take no tuple nested in a tuple."""

    range_m: float  # sonar range [m]
    pool: int  # sonar max-pool size
    period: int  # sonar update period [steps]
    gamma_c: float  # obstacle-reward shape (model §5)
    eps_c: float
    beta_sum: float
    c_chi: float  # reward weights (model §5)
    c_ups: float
    c_phi: float
    c_p: float
    c_dr: float
    c_ds: float
    # PathColav3d-v1 (all off / zero in v0)
    residual: bool  # actions are residuals on the LOS + PID autopilot
    residual_scale: float
    c_track: float  # cross-track term weight and length scale [m]
    track_sigma: float
    success_bonus: float
    c_miss: float  # per metre of final miss distance
    path_on_estimate: bool  # path-following reward terms on the estimate (RewardConfig)
    oa_floor: bool  # r_oa reads the true scan after the seabed removal (RewardConfig)
    n_sonar: int  # pooled sonar values in the observation (they follow the 14 states)
    n_extra: int  # v1 observation values after the sonar
    alt_on: bool  # the altimeter runs (v1 observation "altitude", or the seabed removal)
    alt_range: float  # its range [m] and noise (already scaled by sensors.noise)
    alt_s0: float
    alt_frac: float
    alt_drop: float
    alt_noisy: bool


class SonarArrays(NamedTuple):
    """The sonar's rays and readings, and the obstacle-avoidance reward they feed."""

    rays: np.ndarray  # (R, C, 3) body-frame unit directions
    beta: np.ndarray  # (R, C) sector weights
    dist: np.ndarray  # (N, R, C) ray distances [m]
    pooled: np.ndarray  # (N, R', C') pooled closeness image [-]
    r_oa: np.ndarray  # (N,) obstacle-avoidance reward, held between scans
    dist_oa: np.ndarray  # (N, R, C) what r_oa reads with oa_floor ((N, 0, 0) without) [m]


class EnvArrays(NamedTuple):
    """Per-env buffers of the step: inputs, the measured state, outputs and bookkeeping."""

    fin_cmd: np.ndarray  # (N, 2) fin commands [rad]
    steps: np.ndarray  # (N,) int64 steps of the episode
    xi: np.ndarray  # (N, K) standard-normal draws of the current speed, one per step
    meas: np.ndarray  # (N, 15) measured state (sensors.navigation): [eta, nu_r, v_c^n]
    clearance: np.ndarray  # (N,) distance to the nearest obstacle surface [m]
    scales: np.ndarray  # (14,) observation normalisation
    terms: np.ndarray  # (N, T) reward terms of the last step
    obs: np.ndarray  # (N, D) float32 observation
    reward: np.ndarray  # (N,)
    stats: np.ndarray  # (N, 7) episode accumulators, columns RETURN ...
    flags: np.ndarray  # (N, 4) bool, columns COLLIDED ...
    reason: np.ndarray  # (N,) int64 end reason (sim.episode.END_REASONS), 0 while running
    lam: np.ndarray  # (N,) lambda_r of the episode
    ap_int: np.ndarray  # (N, 2) autopilot integrators (v1 residual actions)
    ap_gains: np.ndarray  # (6,) autopilot gains
    ahead_d: np.ndarray  # (A,) path-ahead offsets [m] (v1)
    ahead: np.ndarray  # (N, A, 2) path turn ahead [rad] (v1)
    obs_flags: np.ndarray  # (5,) int64 v1 observation switches
    obs_scales: np.ndarray  # (3,) v1 observation scales
    active: np.ndarray  # (N,) bool: still running within a repeated action (v1)


# Columns of AUVBatch.stats (episode accumulators) and AUVBatch.flags
# SHAPED: the return without terminal penalties, which is what the reward floor watches
RETURN, ERR_SUM, IAE_E, IAE_H, EFFORT, MIN_CLEARANCE, SHAPED = range(7)
COLLIDED, SUCCESS, TERMINATED, TRUNCATED = range(4)


@njit(cache=True)
def _sense(n, s, ob, sn, c, nv, nc, al, step):
    """Sonar scan of vehicle n, its pooled closeness image and r_oa. The scan is cast from
    the true pose (the sensor is on the vehicle); r_oa reads the true distances sn.dist, the
    observation's image the measured ones (sensors.sonar_noise; then the vehicle's
    despeckling and seabed removal, if on, the latter with the altimeter's last reading al
    and the true roll and pitch, whose AHRS errors of 0.2 deg are small beside its margin;
    latency: the previous scan). With `RewardConfig.oa_floor_removed`, r_oa reads the true
    distances after the same seabed removal."""
    x = s.x
    scan_kernel(ob, n, x[n, :3], x[n, 3:6], sn.rays, c.range_m, sn.dist[n])
    img = sn.dist[n]
    if nc.sonar_on or nc.persistence > 0.0 or nc.floor > 0.0:
        img = nv.dist_meas[n]
        if nc.sonar_on:  # this scan's draws: numbers step R C + ray of the sonar's stream
            corrupt_scan(sn.dist[n], nv.keys[n, 1], step * img.size, c.range_m, nc.sonar_s0,
                         nc.sonar_frac, nc.p_drop, nc.p_clutter, img)  # fmt: skip
        else:
            img[:, :] = sn.dist[n]
        if nc.persistence > 0.0:  # the vehicle's despeckling, before the latency
            persistent_scan(img, nv.dist_hist[n], step == 0, c.range_m, nc.persistence)
        if nc.floor > 0.0:  # the vehicle's seabed removal
            floor_filter(img, x[n, 3:6], sn.rays, al.altitude[n], c.range_m, c.alt_range,
                         nc.floor, nc.floor_clear, nc.floor_slope)  # fmt: skip
    if nc.latency:  # the observation shows the previous scan (the first: itself), pooled
        pending = nv.pooled_next[n]  # when it was measured
        if step > 0:
            sn.pooled[n, :, :] = pending
        pool_closeness_kernel(img, c.range_m, c.pool, pending)
        if step == 0:
            sn.pooled[n, :, :] = pending
    else:
        pool_closeness_kernel(img, c.range_m, c.pool, sn.pooled[n])
    dist = sn.dist[n]
    if c.oa_floor and (nc.sonar_on or nc.persistence > 0.0):
        # the avoidance reward sees what the vehicle keeps as obstacles, in the true scan
        dist = sn.dist_oa[n]
        dist[:, :] = sn.dist[n]
        floor_filter(dist, x[n, 3:6], sn.rays, al.altitude[n], c.range_m, c.alt_range, nc.floor,
                     nc.floor_clear, nc.floor_slope)  # fmt: skip
    elif c.oa_floor:  # exact readings: the image above is that already (latency aside)
        dist = img
    sn.r_oa[n] = obstacle_reward(dist, sn.beta, c.beta_sum, c.range_m, c.gamma_c, c.eps_c)


@njit(cache=True, inline="always")
def _track_estimate(n, knots, qc, qb, qa, m, end, p, v_n, g, track):
    """Guidance of vehicle n's estimated position p[n] and ground velocity v_n[n] into
    track[n] (knots ... end: the `PathArrays` fields of those names, m its `n`).

    The closest point follows from the last one by one Newton step on
    P'(u) . (P(u) - p) = 0, limited to [u - back, u + ahead] and to the path, instead of the
    truth's windowed search: the estimate moves about 0.15 m a step, so one quadratic step
    keeps it converged, and after a position fix it catches up within a few steps
    (tests/sensors/test_navigation.py compares it with the truth's). The point and tangent at
    the new parameter are the Taylor expansion of the evaluation at the old one (the path is
    a blend of quadratics, so the remainder is third order in a step of 0.15 m): one path
    evaluation a step. Inlined, arrays bound before the env step's loop (docs/architecture.md)."""
    u0 = track[n, gd.U]
    P, D, DD = path_eval(knots[n], qc[n], qb[n], qa[n], m[n], u0)
    px, py, pz = p[n, 0], p[n, 1], p[n, 2]
    rx, ry, rz = P[0] - px, P[1] - py, P[2] - pz
    gv = D[0] * rx + D[1] * ry + D[2] * rz
    gg = DD[0] * rx + DD[1] * ry + DD[2] * rz + D[0] * D[0] + D[1] * D[1] + D[2] * D[2]
    du = min(max(-gv / gg, -g.back), g.ahead) if gg > 0.0 else 0.0
    u = min(max(u0 + du, knots[n, 0]), knots[n, m[n] - 1])
    du = u - u0
    Pu = (P[0] + (D[0] + 0.5 * DD[0] * du) * du, P[1] + (D[1] + 0.5 * DD[1] * du) * du,
          P[2] + (D[2] + 0.5 * DD[2] * du) * du)  # fmt: skip
    Du = (D[0] + DD[0] * du, D[1] + DD[1] * du, D[2] + DD[2] * du)
    r = gd.guidance_kernel(Pu, Du, p[n], v_n[n], g.lookahead)
    track[n, gd.U] = u
    for j in range(8):
        track[n, gd.E + j] = r[j]
    track[n, gd.DIST_END] = math.sqrt((px - end[n, 0]) ** 2 + (py - end[n, 1]) ** 2
                                      + (pz - end[n, 2]) ** 2)  # fmt: skip


@njit(cache=True)
def _observe_extras(n, seen, knots, qc, qb, qa, m, length, fins, fin_max, lam_n, ahead_d,
                    ahead, flags, scales, obs, c, altitude):  # fmt: skip
    """v1's observation values after the sonar (`observation.observe_extras_one`), with the
    path's turn ahead of vehicle n's closest point; seen: the guidance errors it observes;
    knots ... length: the `PathArrays` fields of those names (m its `n`), bound before the
    env step's loop (a struct's field read in it costs a reference count up and down)."""
    kn, c_, b_, a_ = knots[n], qc[n], qb[n], qa[n]
    for a in range(ahead_d.shape[0]):
        u2 = min(seen[n, gd.U] + ahead_d[a], length[n])
        _, D, _ = path_eval(kn, c_, b_, a_, m[n], u2)
        ahead[n, a, 0] = ssa(math.atan2(D[1], D[0]) - seen[n, gd.CHI_P])
        ahead[n, a, 1] = ssa(math.atan2(-D[2], math.hypot(D[0], D[1])) - seen[n, gd.UPS_P])
    observe_extras_one(n, len(STATE_NAMES) + c.n_sonar, seen[n, gd.E], seen[n, gd.H],
                       seen[n, gd.DIST_END], fins, fin_max, ahead[n], lam_n, flags, scales,
                       obs, altitude)  # fmt: skip


@njit(cache=True)
def _store(a, n, value):
    """a[n] = value. The parallel compilation lost this write to the end-reason array when
    written in the loop body itself (numba 0.68), even through a local name."""
    a[n] = value


def _step_body(action, s, vc, k, M_inv, pa, g, ob, sn, e, ep, c, nv, nc, al):
    """One step of every active vehicle: s `VehicleState`, vc `VehicleConsts`, k / M_inv the
    vehicle model, pa `PathArrays`, g `GuidanceConsts`, ob `ObstacleBatch`, sn `SonarArrays`,
    e `EnvArrays`, ep `EpisodeConsts`, c `EnvConsts`, nv / nc the sensor models'
    `NavArrays` / `NavConsts` (sensors.navigation), al `AltimeterArrays`.

    Every array the loop reads or writes is taken out of its struct once, here, before the
    loop: two reasons, both measured with numba 0.68.
    - Speed: each use of a struct's array field inside the loop costs an atomic reference
      count up and down (NRT_incref / NRT_decref, about half the step's time when the loop
      body read the fields directly); names bound here are counted once per call.
    - Correctness: in the parallel compilation, writes through a struct field inside the
      loop (e.steps[n] += 1) were lost; writes through these names are kept (the end
      reason through `_store`). tests/envs/test_kernel.py compares both compilations."""
    x, fins, v_n, track, finite = s.x, s.fins, s.v_n, s.track, s.finite
    terms, stats, flags, obs, reward = e.terms, e.stats, e.flags, e.obs, e.reward
    fin_cmd, steps, reason, clearance, active = e.fin_cmd, e.steps, e.reason, e.clearance, e.active
    xi, meas, lam, ap_int, ap_gains = e.xi, e.meas, e.lam, e.ap_int, e.ap_gains
    scales, ahead_d, ahead, obs_flags, obs_scales = (e.scales, e.ahead_d, e.ahead, e.obs_flags,
                                                     e.obs_scales)  # fmt: skip
    v_c_n, r_oa, pooled, length = s.v_c_n, sn.r_oa, sn.pooled, pa.length
    knots, qc, qb, qa, pn, pend = pa.knots, pa.qc, pa.qb, pa.qa, pa.n, pa.end
    keys, bias, walk, white, dvl, dvl_ok = (nv.keys, nv.bias, nv.walk, nv.white, nv.dvl,
                                            nv.dvl_ok)  # fmt: skip
    psi_bias, p_est, v_est, P_nav, P_c, c_est = (nv.psi_bias, nv.p_est, nv.v_est, nv.P_nav,
                                                 nv.P_c, nv.c_est)  # fmt: skip
    usbl, fix_age, fix_count = nv.usbl, nv.fix_age, nv.fix_count
    o_c, o_r, o_n, o_cc, o_ca, o_cr, o_ch, o_cn = (ob.sphere_center, ob.sphere_radius,
                                                   ob.n_spheres, ob.cyl_center, ob.cyl_axis,
                                                   ob.cyl_radius, ob.cyl_half_length,
                                                   ob.n_cylinders)  # fmt: skip
    t_id, t_h, t_geom, t_size, o_moving = ob.ter_id, ob.ter_h, ob.ter_geom, ob.ter_size, ob.moving
    # What the agent observes, and the autopilot under v1's residual actions flies on: the
    # estimate with the navigation models on, else the truth.
    seen, seen_rates = (nv.track, meas) if nc.nav_on else (track, x)
    pf = seen if c.path_on_estimate else track  # what the path-following reward terms read
    for n in prange(x.shape[0]):
        if not active[n]:  # finished earlier within a repeated action (v1)
            continue
        if c.residual:  # v1: the action corrects the autopilot's command
            cr, cs = residual_command(n, action, seen[n, gd.CHI_ERR], seen[n, gd.UPS_ERR],
                                      seen_rates[n, 11], seen_rates[n, 10], ap_int, ap_gains,
                                      c.residual_scale, vc.h)  # fmt: skip
        else:
            cr, cs = action[n, 0], action[n, 1]
        fin_cmd[n, 0] = cr * vc.fin_max
        fin_cmd[n, 1] = cs * vc.fin_max
        xi_n = xi[n, steps[n] % xi.shape[1]]
        vehicle_step(n, s, fin_cmd, xi_n, vc, k, M_inv)
        steps[n] += 1
        if diverged(x[n], finite[n], ep):
            # No NaN or runaway number leaves the kernel: the episode ends with a penalty.
            finite[n] = False
            for j in range(terms.shape[1]):
                terms[n, j] = 0.0
            terms[n, TERMINAL] = ep.penalty
            for j in range(obs.shape[1]):
                obs[n, j] = 0.0
            reward[n] = ep.penalty
            stats[n, RETURN] += ep.penalty
            _store(reason, n, DIVERGED)
            flags[n, SUCCESS] = False
            flags[n, TERMINATED] = True
            flags[n, TRUNCATED] = False
            continue
        track_one_arrays(n, knots, qc, qb, qa, pn, pend, x, v_n, g, track)
        if o_moving[n]:
            advance_obstacles(ob, n, vc.h)
        clearance[n] = clearance_arrays(o_c, o_r, o_n, o_cc, o_ca, o_cr, o_ch, o_cn, t_id, t_h,
                                        t_geom, t_size, n, x[n, 0], x[n, 1], x[n, 2])  # fmt: skip
        if steps[n] % c.period == 0:
            _sense(n, s, ob, sn, c, nv, nc, al, steps[n])
        if c.alt_on:
            altimeter_one(n, ob, x[n, :3], x[n, 3:6], al, c.alt_range, c.alt_s0, c.alt_frac,
                          c.alt_drop, c.alt_noisy, steps[n])  # fmt: skip
        # The observation (model §4) from the measured state and the sonar image
        if nc.nav_on:  # sensors and estimator; guidance errors of the estimated position
            navigate_arrays(n, steps[n], x, v_n, keys, bias, walk, white, dvl, dvl_ok,
                            psi_bias, p_est, v_est, P_nav, P_c, c_est, usbl, fix_age,
                            fix_count, nc, meas)  # fmt: skip
            _track_estimate(n, knots, qc, qb, qa, pn, pend, p_est, v_est, g, seen)
        else:
            measure_state(n, x, v_c_n, meas)
        observe_one(n, meas, seen[n, gd.CHI_ERR], seen[n, gd.UPS_ERR], pooled, scales, obs)
        if c.n_extra > 0:  # v1 (a do-nothing call per step measured 1.7x slower for v0's step)
            _observe_extras(n, seen, knots, qc, qb, qa, pn, length, fins, vc.fin_max, lam[n],
                            ahead_d, ahead, obs_flags, obs_scales, obs, c,
                            al.altitude[n])  # fmt: skip
        # The reward terms (model §5): the truth's, the path-following ones from pf
        reward_terms_one(n, lam[n], c.c_chi, c.c_ups, c.c_phi, c.c_p, c.c_dr, c.c_ds,
                         pf[n, gd.CHI_ERR], pf[n, gd.UPS_ERR], r_oa[n], x[n, 3], x[n, 9],
                         fins[n, 0] / vc.fin_max, fins[n, 1] / vc.fin_max, terms)  # fmt: skip
        terms[n, CROSS_TRACK] = (cross_track_reward(lam[n], c.c_track, c.track_sigma,
                                                    pf[n, gd.E], pf[n, gd.H])
                                 if c.c_track != 0.0 else 0.0)  # fmt: skip
        # Terminal rewards of this step, then the episode rules (sim.episode) decide
        collision = clearance[n] < ep.safety_radius
        terms[n, TERMINAL] = ep.penalty if collision and not flags[n, COLLIDED] else 0.0
        flags[n, COLLIDED] |= collision
        success = track[n, gd.DIST_END] < ep.success_radius and not flags[n, COLLIDED]
        if success:  # v1's arrival term (zero in v0)
            terms[n, ARRIVAL] = c.success_bonus
        elif track[n, gd.U] >= length[n] - ep.end_margin:
            terms[n, ARRIVAL] = c.c_miss * track[n, gd.DIST_END]
        else:
            terms[n, ARRIVAL] = 0.0
        r = 0.0
        for j in range(terms.shape[1]):
            r += terms[n, j]
        reward[n] = r
        stats[n, RETURN] += r
        stats[n, SHAPED] += r - terms[n, TERMINAL]
        ex, hv = track[n, gd.E], track[n, gd.H]  # the episode's metrics: the truth's errors
        stats[n, ERR_SUM] += math.sqrt(ex * ex + hv * hv)
        stats[n, IAE_E] += abs(ex) * vc.h
        stats[n, IAE_H] += abs(hv) * vc.h
        stats[n, EFFORT] += (fins[n, 0] ** 2 + fins[n, 1] ** 2) / vc.fin_max**2 * vc.h
        stats[n, MIN_CLEARANCE] = min(stats[n, MIN_CLEARANCE], clearance[n])
        why = episode_end(False, flags[n, COLLIDED], track[n, gd.DIST_END], track[n, gd.U],
                          length[n], steps[n], stats[n, SHAPED], ep)  # fmt: skip
        _store(reason, n, why)
        flags[n, SUCCESS] = why == REASON_SUCCESS
        flags[n, TERMINATED] = is_terminal(why)
        flags[n, TRUNCATED] = is_truncation(why)


def _variant(fn, name: str):
    """`fn` under another name: numba names its cache files after the function, so the
    serial and parallel compilations of one body must not share one (sharing them, the
    serial dispatcher was seen loading code that dropped the kernel's writes to e.steps)."""
    f = types.FunctionType(fn.__code__, fn.__globals__, name, fn.__defaults__, fn.__closure__)
    f.__qualname__ = name
    return f


# The same body compiled twice: threads pay off only for larger batches.
_step_parallel = njit(cache=True, parallel=True)(_variant(_step_body, "_step_body_parallel"))
_step_serial = njit(cache=True)(_variant(_step_body, "_step_body_serial"))
# The parallel kernel runs from this many envs, and only with more than one thread
# (benchmarks/bench_threads.py, 2 cores, idle, workqueue layer: parallel / serial 0.6-0.8 at
# 64 envs, 0.8-1.1 at 128-256, 1.2 at 512, 1.5-1.7 at 1024-4096; waking workqueue's sleeping
# workers costs more than omp's spinning ones did, where it won from 64).
PARALLEL_MIN_ENVS = 512


@njit(cache=True)
def _clip_finite(a, out):
    """out = clip(a, -1, 1) and True, or False (out unspecified) if a holds NaN or inf: the
    check and the clip of `AUVBatch.check_actions` in one compiled call (a few NumPy calls
    cost ~10 us a step, most of the single env's overhead)."""
    for n in range(a.shape[0]):
        for k in range(a.shape[1]):
            v = a[n, k]
            if not math.isfinite(v):
                return False
            out[n, k] = min(max(v, -1.0), 1.0)
    return True


@njit(cache=True)
def _refresh(n, s, vc, pa, g, ob, sn, e, c, nv, nc, al):
    """Sensing and observation of vehicle n right after a reset (the first scan, model §4)."""
    x = s.x
    e.clearance[n] = obstacle_clearance(ob, n, x[n, 0], x[n, 1], x[n, 2])
    if c.alt_on:
        altimeter_one(n, ob, x[n, :3], x[n, 3:6], al, c.alt_range, c.alt_s0, c.alt_frac,
                      c.alt_drop, c.alt_noisy, 0)  # fmt: skip
    if nc.nav_on:  # the estimator starts from a fix; its closest point from the truth's
        nav_reset(n, x, nv, nc)
        for j in range(s.track.shape[1]):
            nv.track[n, j] = s.track[n, j]
    _sense(n, s, ob, sn, c, nv, nc, al, 0)
    if nc.nav_on:
        navigate(n, 0, x, s.v_n, nv, nc, e.meas)
    else:
        measure_state(n, x, s.v_c_n, e.meas)
    _observe_path(n, s, vc, pa, g, sn, e, c, nv, nc, al)


@njit(cache=True)
def _observe_path(n, s, vc, pa, g, sn, e, c, nv, nc, al):
    """Vehicle n's guidance on its path and its observation from the measured row e.meas, as
    in the step (`_step_body`): after a reset (`_refresh`) and after a new path
    (`AUVBatch.reroute`)."""
    seen = nv.track if nc.nav_on else s.track
    if nc.nav_on:
        _track_estimate(n, pa.knots, pa.qc, pa.qb, pa.qa, pa.n, pa.end, nv.p_est, nv.v_est, g,
                        nv.track)  # fmt: skip
    observe_one(n, e.meas, seen[n, gd.CHI_ERR], seen[n, gd.UPS_ERR], sn.pooled, e.scales, e.obs)
    if c.n_extra > 0:
        _observe_extras(n, seen, pa.knots, pa.qc, pa.qb, pa.qa, pa.n, pa.length, s.fins,
                        vc.fin_max, e.lam[n], e.ahead_d, e.ahead, e.obs_flags, e.obs_scales,
                        e.obs, c, al.altitude[n])  # fmt: skip


def _entry_point(kernel, args):
    """The compiled function numba's dispatcher chose for these arguments (the types of the
    step's and the reset's arguments never change after their first call). Calling it
    directly skips the per-call type dispatch, which types every field of the NamedTuple
    arguments in Python: measured ~80 us of a ~160 us single-env step, ~20 of a terrain
    reset's ~270 us. (Only the dispatcher's own compile is used:
    an explicit `kernel.compile(signature)` gave a kernel that ignored its actions.)"""
    if not hasattr(kernel, "overloads"):  # not a numba dispatcher (e.g. a test's wrapper)
        return kernel
    sig = tuple(kernel.typeof_pyval(v) for v in args)
    overload = kernel.overloads.get(sig)
    return kernel if overload is None else overload.entry_point


def _placeholder_path(n_waypoints: int) -> QPMIPath:
    return QPMIPath(np.column_stack([np.arange(n_waypoints) * 10.0, np.zeros((n_waypoints, 2))]))


class AUVBatch:
    """N copies of the task on one scenario (name or TOML file), one compiled step for all.

    `step` returns (obs (N, 78) float32, reward (N,), terminated (N,), truncated (N,)); the
    caller decides about resets (`reset_env`). Per-env quantities are public arrays; `info(i)`
    builds the info dict of env i.
    """

    def __init__(
        self,
        num_envs: int,
        scenario: str | Path = "beginner",
        lambda_r: float | None = None,
        config: EnvConfig | None = None,
    ) -> None:
        if (isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer))
                or not 1 <= num_envs <= MAX_NUM_ENVS):  # fmt: skip
            raise ValueError(f"num_envs must be an integer in [1, {MAX_NUM_ENVS:,}], got "
                             f"{num_envs!r}")  # fmt: skip
        cfg = config or EnvConfig()
        if lambda_r is not None:
            cfg = cfg.replace(reward={"lambda_r": lambda_r})
        self.config = cfg
        self.num_envs = N = int(num_envs)
        self.source = ScenarioSource(scenario, cfg.scenario, cfg.current)
        self.scenario_name = self.source.name
        self.sim = Simulator([_placeholder_path(self.source.max_waypoints)] * N, cfg.vehicle,
                             cfg.speed, cfg.h, cfg.lookahead)  # fmt: skip
        s, r, ep = cfg.sonar, cfg.reward, cfg.episode
        self.rays = np.ascontiguousarray(ray_directions(s))
        self.beta = np.ascontiguousarray(sector_weights(s, r.eps_oa))
        ob, act = cfg.observation, cfg.action
        pr, pc = s.pooled_shape
        self.obs_names = obs_names(cfg)
        self.consts = EnvConsts(
            range_m=s.range_m,
            pool=s.pool,
            period=s.update_period_steps,
            gamma_c=r.gamma_c,
            eps_c=r.eps_c,
            beta_sum=float(self.beta.sum()),
            c_chi=r.c_chi,
            c_ups=r.c_upsilon,
            c_phi=r.c_phi,
            c_p=r.c_p,
            c_dr=r.c_delta_r,
            c_ds=r.c_delta_s,
            residual=act.residual,
            residual_scale=act.residual_scale,
            c_track=r.c_track,
            track_sigma=r.track_sigma,
            success_bonus=r.success_bonus,
            c_miss=r.c_miss,
            path_on_estimate=r.path_on_estimate,
            oa_floor=r.oa_floor_removed and cfg.sensors.sonar_floor_m > 0,
            n_sonar=pr * pc,
            n_extra=len(ob.extra_names()),
            alt_on=ob.altitude or cfg.sensors.sonar_floor_m > 0,
            alt_range=cfg.altimeter.range_m,
            alt_s0=cfg.sensors.noise * cfg.altimeter.sigma_m,
            alt_frac=cfg.sensors.noise * cfg.altimeter.sigma_frac,
            alt_drop=cfg.sensors.noise * cfg.altimeter.dropout,
            alt_noisy=ob.altitude and cfg.sensors.noise > 0,
        )
        self.episode_consts = ep.consts()
        self.obstacles = ObstacleBatch.empty(N, self.source.max_obstacles,
                                             self.source.max_cylinders,
                                             self.source.terrain_bank(N))  # fmt: skip
        self.altimeter = AltimeterArrays.empty(N, cfg.altimeter.range_m)
        oa_shape = (N, s.n_rows, s.n_cols) if self.consts.oa_floor else (N, 0, 0)
        self.sonar = SonarArrays(self.rays, self.beta, np.full((N, s.n_rows, s.n_cols), s.range_m),
                                 np.zeros((N, pr, pc)), np.zeros(N),
                                 np.zeros(oa_shape))  # fmt: skip
        self.obs_dim = len(self.obs_names)
        # Current-speed noise from the env's generator, one column per step, drawn in chunks
        # of at most XI_CHUNK steps (a long time limit does not pre-allocate its whole noise).
        rz = cfg.randomization
        self._current_everywhere = rz.current_all_levels and self.source.is_random
        noisy = self.source.has_noisy_current or (self._current_everywhere
                                                  and self.source_current().sigma > 0)  # fmt: skip
        self._xi_chunk = min(ep.max_steps, XI_CHUNK) if noisy else 1
        self.arrays = EnvArrays(
            fin_cmd=np.zeros((N, 2)), steps=np.zeros(N, dtype=np.int64),
            xi=np.zeros((N, self._xi_chunk)), meas=np.zeros((N, MEASURED_DIM)),
            clearance=np.full(N, np.inf), scales=cfg.observation.scales(),
            terms=np.zeros((N, len(REWARD_TERMS))),
            obs=np.zeros((N, self.obs_dim), dtype=np.float32), reward=np.zeros(N),
            stats=np.zeros((N, 7)), flags=np.zeros((N, 4), dtype=np.bool_),
            reason=np.zeros(N, dtype=np.int64), lam=np.full(N, r.lambda_r),
            ap_int=np.zeros((N, 2)), ap_gains=act.gain_array(),
            ahead_d=np.asarray(ob.path_ahead, dtype=np.float64),
            ahead=np.zeros((N, len(ob.path_ahead), 2)),
            obs_flags=np.array([ob.track_errors, ob.distance_to_end, ob.fins, ob.lambda_r,
                                ob.altitude], dtype=np.int64),
            obs_scales=np.array([ob.track_error_scale, ob.distance_scale, ob.altitude_scale]),
            active=np.ones(N, dtype=np.bool_),
        )  # fmt: skip
        # Sensor models and navigation (sensors.navigation); exact sensing: nothing drawn
        self.nav_consts = cfg.sensors.consts(cfg.h)
        shapes = ((s.n_rows, s.n_cols), (pr, pc))  # the sonar image, raw and pooled
        self.nav = NavArrays.empty(N, self.nav_consts, cfg.sensors, *shapes)
        self._noisy_current = np.zeros(N, dtype=np.bool_)
        e = self.arrays  # the public per-env arrays, under their old names
        self.obs, self.reward, self.terms, self.steps = e.obs, e.reward, e.terms, e.steps
        self.stats, self.flags, self.lam, self.clearance = e.stats, e.flags, e.lam, e.clearance
        self.xi, self.r_oa, self.pooled, self.dist = (
            e.xi,
            self.sonar.r_oa,
            self.sonar.pooled,
            self.sonar.dist,
        )
        self.t_start = np.zeros(N)
        self.scenarios: list[Scenario | None] = [None] * N
        self.rngs: list[np.random.Generator | None] = [None] * N
        self._parallel = N >= PARALLEL_MIN_ENVS
        self._cmd = np.zeros((N, 2))
        self.repeat = cfg.action.repeat
        self._sum_reward = np.zeros(N)  # sums over a repeated action
        self._sum_terms = np.zeros_like(self.terms)
        self._start_checked = False
        self._entries: dict = {}  # kernel -> its compiled entry point, after its first step

    def __getstate__(self) -> dict:
        # A compiled entry point does not pickle; a copy finds its own at its first step.
        return {**self.__dict__, "_entries": {}}

    # ----------------------------------------------------------------------------------------
    def seed_env(self, i: int, seed: int | None) -> None:
        """Give env i a fresh generator `numpy.random.default_rng(seed)`."""
        self.rngs[i] = np.random.default_rng(seed)

    def reset_env(self, i: int) -> None:
        """Draw a new episode for env i from its generator and start it."""
        if self.rngs[i] is None:
            self.rngs[i] = np.random.default_rng()
        rng = self.rngs[i]
        sc = self.source.sample(rng)
        self.scenarios[i] = sc
        sim, e = self.sim, self.arrays
        sim.reset(i, sc.x0, sc.path, sc.current, sc.current_params)
        self.obstacles = set_obstacles(self.obstacles, i, sc.obstacle_centers, sc.obstacle_radii,
                                       sc.cylinders, sc.terrain,
                                       0 if not self.source.is_random else i,
                                       sc.obstacle_velocities,
                                       sc.cylinder_velocities, sc.tracks)  # fmt: skip
        noisy = self._xi_chunk > 1 and sc.current_params is not None and sc.current_params.sigma > 0
        if noisy:
            e.xi[i] = rng.standard_normal(self._xi_chunk)
        lr = self.config.reward.lambda_r_range
        if lr:  # v1: a lambda-conditioned policy sees a new trade-off every episode
            e.lam[i] = rng.uniform(lr[0], lr[1])
        # Domain randomisation and sensor noise draw after everything above, so that an
        # episode's world is the same with them on or off.
        rz = self.config.randomization
        if self._current_everywhere and sc.current_params is None:
            cur = GaussMarkovCurrent.random(rng, self.source_current())
            sim.reset(i, sc.x0, None, (cur.V, cur.alpha, cur.beta), cur.params)
            noisy = self._xi_chunk > 1 and cur.params.sigma > 0
            if noisy:
                e.xi[i] = rng.standard_normal(self._xi_chunk)
        self._noisy_current[i] = noisy
        sim.scales[i] = 1.0
        if rz.scales_model:
            rz.draw(rng, sim.scales[i])
        if self.nav_consts.nav_on:  # its own streams, keyed from the env's generator
            episode_keys(rng, self.nav.keys[i])
            self.nav.usbl[i] = self.config.sensors.transducer(sc.path.waypoints[0])
        if self.consts.alt_noisy:  # the altimeter's own stream, after everything above
            episode_keys(rng, self.altimeter.keys[i : i + 1])
        e.ap_int[i] = 0.0
        e.steps[i] = 0
        e.terms[i] = 0.0
        e.stats[i] = 0.0
        e.flags[i] = False
        e.reason[i] = 0
        self.t_start[i] = time.perf_counter()
        self._call(_refresh, (i, sim.state, sim.consts, sim.paths.arrays, sim.guidance,
                              self.obstacles, self.sonar, e, self.consts, self.nav,
                              self.nav_consts, self.altimeter))  # fmt: skip
        e.stats[i, MIN_CLEARANCE] = e.clearance[i]
        if not self._start_checked and not self.source.is_random:
            # A fixed scenario is checked once; random levels are built to pass (tested).
            self._check_start(i)
            self._start_checked = True

    def reroute(self, i: int, path: QPMIPath) -> None:
        """Let env i follow `path` from now on, mid-episode (a deliberative layer's new plan,
        `auv3d.analysis.replanning`): its guidance, the reward's path terms, the episode's end
        of path and success radius (the last waypoint) refer to `path` from the next step on,
        and its observation `obs[i]` is recomputed on it now. The vehicle, its sensors and
        estimator, the obstacles and the step count go on unchanged."""
        if not isinstance(path, QPMIPath):
            raise ValueError(f"reroute needs a QPMIPath, got {type(path).__name__}")
        sim = self.sim
        sim.set_path(i, path)
        if self.nav_consts.nav_on:  # the estimate's closest point: a global search, once
            self.nav.track[i, gd.U] = path.closest(self.nav.p_est[i])
        _observe_path(i, sim.state, sim.consts, sim.paths.arrays, sim.guidance, self.sonar,
                      self.arrays, self.consts, self.nav, self.nav_consts,
                      self.altimeter)  # fmt: skip

    def source_current(self) -> CurrentParams:
        """The Gauss-Markov parameters random levels draw their current with."""
        return self.source.current_params or CurrentParams()

    def _check_start(self, i: int) -> None:
        sim = self.sim
        path = sim.paths.paths[i]
        u = sim.track[i, gd.U]
        offset = float(np.linalg.norm(sim.x[i, :3] - path.position(u)))
        goal = path.waypoints[-1]  # input check: a goal inside an obstacle's safety region
        goal_clear = float(obstacle_clearance(self.obstacles, i, goal[0], goal[1], goal[2]))
        check_start(sim.x[i], offset, float(self.clearance[i]), float(sim.track[i, gd.DIST_END]),
                    self.config.episode, self.scenario_name, goal_clear)  # fmt: skip

    # ----------------------------------------------------------------------------------------
    def check_actions(self, actions) -> np.ndarray:
        """(N, 2) finite real actions, clipped to [-1, 1]; anything else is a ValueError."""
        raw = np.asarray(actions)
        if raw.dtype.kind not in "fiu":  # strings, complex numbers, objects, booleans
            raise ValueError(f"actions must be real numbers, got dtype {raw.dtype}")
        a = raw.astype(np.float64, copy=False)
        if a.shape != (self.num_envs, 2):
            raise ValueError(f"actions must have shape ({self.num_envs}, 2), got {a.shape}")
        if not _clip_finite(a, self._cmd):
            raise ValueError("actions contain NaN or inf")
        return self._cmd

    def _kernel_args(self, actions: np.ndarray) -> tuple:
        """The step kernel's arguments (`_step_body`) for checked `actions` (N, 2)."""
        sim = self.sim
        return (actions, sim.state, sim.consts, sim.model.coef, sim.model.M_inv,
                sim.paths.arrays, sim.guidance, self.obstacles, self.sonar, self.arrays,
                self.episode_consts, self.consts, self.nav, self.nav_consts,
                self.altimeter)  # fmt: skip

    def _step_once(self, actions):
        a = self.check_actions(actions)
        e = self.arrays
        if self._xi_chunk > 1:
            self._refill_noise()
        args = self._kernel_args(a)
        if self._parallel and get_num_threads() > 1:
            with launch_lock:  # common/threads.py
                self._call(_step_parallel, args)
        else:
            self._call(_step_serial, args)
        return e.obs, e.reward, e.flags[:, TERMINATED], e.flags[:, TRUNCATED]

    def _call(self, kernel, args: tuple) -> None:
        """kernel(*args): the first call through numba's dispatcher (it compiles or loads the
        cache), later ones straight to the compiled entry point (`_entry_point`): the
        arguments' types never change, the arrays are the batch's own."""
        entry = self._entries.get(kernel)
        if entry is not None:
            entry(*args)
            return
        kernel(*args)
        self._entries[kernel] = _entry_point(kernel, args)

    def _refill_noise(self) -> None:
        """Next chunk of current-speed draws for envs that used up theirs (only episodes
        longer than XI_CHUNK steps get here)."""
        e, k = self.arrays, self._xi_chunk
        for i in np.flatnonzero((e.steps % k == 0) & (e.steps > 0) & self._noisy_current):
            e.xi[i] = self.rngs[i].standard_normal(k)

    def step(self, actions, active: np.ndarray | None = None):
        """One decision: the action held for `action.repeat` steps of h (v0: one step); the
        reward and its terms are summed over them, and an env that finishes stops there.

        `active` (N,) bool, if given: only those envs step; the others keep their state and
        observation and get reward 0 (the Gymnasium vector env's next-step autoreset, where
        an env just reset does not step)."""
        if self.repeat == 1:
            if active is None:
                return self._step_once(actions)
            act = self.arrays.active
            act[:] = active
            try:
                self._step_once(actions)
            finally:
                act[:] = True
            self.reward[~active] = 0.0
            self.terms[~active] = 0.0
            return self.obs, self.reward, self.flags[:, TERMINATED], self.flags[:, TRUNCATED]
        a = self.check_actions(actions).copy()
        reward, terms = self._sum_reward, self._sum_terms
        reward[:] = 0.0
        terms[:] = 0.0
        act = self.arrays.active
        act[:] = True if active is None else active
        for _ in range(self.repeat):
            self._step_once(a)
            reward[act] += self.reward[act]
            terms[act] += self.terms[act]
            done = self.flags[:, TERMINATED] | self.flags[:, TRUNCATED]
            act &= ~done
            if not act.any():
                break
        act[:] = True
        self.reward[:] = reward
        self.terms[:] = terms
        return self.obs, self.reward, self.flags[:, TERMINATED], self.flags[:, TRUNCATED]

    # ----------------------------------------------------------------------------------------
    def info(self, i: int, done: bool = False) -> dict:
        """Info dict of env i (after a step or a reset); with `done`, the episode summary."""
        sim = self.sim
        tr = sim.track[i].tolist()  # one conversion of the row: float(tr[k]) each cost more
        finite = bool(sim.finite[i])
        flags = self.flags[i].tolist()
        success, collided = flags[SUCCESS], flags[COLLIDED]
        info = {
            "success": success,
            "collision": collided,
            "diverged": not finite,
            "cross_track_error": tr[gd.E] if finite else 0.0,
            "vertical_track_error": tr[gd.H] if finite else 0.0,
            "progress": tr[gd.U] if finite else 0.0,
            "path_length": float(sim.paths.length[i]),
            "distance_to_end": tr[gd.DIST_END] if finite else math.inf,
            "min_clearance": float(self.clearance[i]),
            "state": sim.x[i].copy() if finite else np.nan_to_num(sim.x[i]),
            "current_ned": sim.v_c_n[i].copy(),
            "reward_terms": dict(zip(REWARD_TERMS, self.terms[i].tolist(), strict=True)),
            "lambda_r": float(self.lam[i]),
            "step": int(self.steps[i]),
        }
        if self.nav_consts.nav_on:  # what the vehicle believes, beside the truth above
            info["position_estimate"] = self.nav.p_est[i].copy()
            info["current_estimate"] = self.nav.c_est[i].copy()
        if done:
            n = max(int(self.steps[i]), 1)
            info["end_reason"] = self.end_reason(i)
            info["is_success"] = success
            info["episode"] = {
                "r": float(self.stats[i, RETURN]),
                "l": int(self.steps[i]),
                "t": time.perf_counter() - self.t_start[i],
            }
            info["episode_summary"] = {
                "scenario": self.scenario_name,
                "lambda_r": float(self.lam[i]),
                "success": success,
                "collision": collided,
                "end_reason": info["end_reason"],
                "return": float(self.stats[i, RETURN]),
                "steps": int(self.steps[i]),
                "time_s": self.steps[i] * sim.h,
                "mean_tracking_error_m": float(self.stats[i, ERR_SUM] / n),
                "iae_cross_track_m_s": float(self.stats[i, IAE_E]),
                "iae_vertical_track_m_s": float(self.stats[i, IAE_H]),
                "min_clearance_m": float(self.stats[i, MIN_CLEARANCE]),
                "control_effort": float(self.stats[i, EFFORT]),
                "progress_fraction": tr[gd.U] / float(sim.paths.length[i]) if finite else 0.0,
                "final_distance_m": tr[gd.DIST_END] if finite else math.inf,
            }
        return info

    def end_reason(self, i: int) -> str:
        """Why env i's episode ended, as the kernel's episode rule decided ("running" if not)."""
        return END_REASONS[int(self.arrays.reason[i])]
