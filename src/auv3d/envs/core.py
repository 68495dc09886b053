"""`AUVBatch`: N environments of the paper's task stepped together in one compiled kernel.

Per vehicle and step (spec §1-§7), composed from the per-concept kernels:

1. `simulator.vehicle_step`: fins, PI thrust, RK4, current;
2. `guidance.track_one`: warm-started closest point, e, h, chi_err, upsilon_err;
3. clearance to the nearest obstacle surface;
4. every `sonar.update_period_steps` steps `sonar.scan_kernel`, the pooled closeness image and
   the obstacle-avoidance reward r_oa (held between scans);
5. `reward.reward_terms_one` and `observation.observe_one`.

Termination, truncation, info dictionaries and resets are NumPy / Python on top. Neither
gymnasium nor torch is imported here: `PathColav3dEnv` (Gymnasium, N = 1) and `AUVVecEnv`
(Stable-Baselines3 VecEnv) are thin shells over this class.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from auv3d.envs.action import residual_command
from auv3d.envs.config import EnvConfig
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
from auv3d.sensors.sonar import pool_closeness_kernel, ray_directions, scan_kernel, sector_weights
from auv3d.sim import guidance as gd
from auv3d.sim.guidance import track_one
from auv3d.sim.simulator import Simulator, vehicle_step
from auv3d.vehicle.rotations import ssa
from auv3d.world.obstacles import ObstacleBatch, set_obstacles
from auv3d.world.obstacles import clearance as obstacle_clearance
from auv3d.world.path import SEARCH_AHEAD, SEARCH_BACK, SEARCH_SPACING, QPMIPath, path_eval
from auv3d.world.scenarios import Scenario, ScenarioSource

__all__ = ["AUVBatch", "EnvConsts"]


class EnvConsts(NamedTuple):
    """Scalar constants of the step kernel (one argument instead of thirty)."""

    h: float
    a_fin: float
    fin_max: float
    thrust_max: float
    u_d: float
    K_p: float
    K_i: float
    e_scale: float
    back: float
    ahead: float
    spacing: float
    lookahead: float
    range_m: float
    pool: int
    period: int
    gamma_c: float
    eps_c: float
    beta_sum: float
    lambda_r: float
    c_chi: float
    c_ups: float
    c_phi: float
    c_p: float
    c_dr: float
    c_ds: float
    success_radius: float
    end_margin: float
    safety_radius: float
    reward_floor: float
    max_steps: int
    collision_terminates: bool
    penalty: float
    # PathColav3d-v1 (all off / zero in v0)
    residual: bool  # actions are residuals on the LOS + PID autopilot
    residual_scale: float
    c_track: float  # cross-track term weight and length scale [m]
    track_sigma: float
    success_bonus: float
    c_miss: float  # per metre of final miss distance
    n_sonar: int  # pooled sonar values in the observation (they follow the 14 states)
    n_extra: int  # v1 observation values after the sonar


# Columns of AUVBatch.stats (episode accumulators) and AUVBatch.flags
# SHAPED: the return without terminal penalties, which is what the reward floor watches
RETURN, ERR_SUM, IAE_E, IAE_H, EFFORT, MIN_CLEARANCE, SHAPED = range(7)
COLLIDED, SUCCESS, TERMINATED, TRUNCATED = range(4)


@njit(cache=True)
def _sense(n, x, ob, rays, beta, c, dist, pooled, r_oa):
    """Sonar scan of vehicle n, its pooled closeness image and r_oa."""
    scan_kernel(ob, n, x[n, :3], x[n, 3:6], rays, c.range_m, dist[n])
    pool_closeness_kernel(dist[n], c.range_m, c.pool, pooled[n])
    r_oa[n] = obstacle_reward(dist[n], beta, c.beta_sum, c.range_m, c.gamma_c, c.eps_c)


@njit(cache=True)
def _observe_extras(n, track, fins, knots, qc, qb, qa, n_wp, length, lam, ahead_d, ahead,
                    obs_flags, obs_scales, obs, c):  # fmt: skip
    """v1's observation values after the sonar of vehicle n (called only when there are any:
    a call per step that does nothing measured 1.7x slower for v0's whole step)."""
    for a in range(ahead_d.shape[0]):  # the path's turn ahead, relative to the closest point
        u2 = min(track[n, gd.U] + ahead_d[a], length[n])
        _, D, _ = path_eval(knots[n], qc[n], qb[n], qa[n], n_wp[n], u2)
        ahead[n, a, 0] = ssa(math.atan2(D[1], D[0]) - track[n, gd.CHI_P])
        ahead[n, a, 1] = ssa(math.atan2(-D[2], math.hypot(D[0], D[1])) - track[n, gd.UPS_P])
    observe_extras_one(n, len(STATE_NAMES) + c.n_sonar, track[n, gd.E], track[n, gd.H],
                       track[n, gd.DIST_END], fins, c.fin_max, ahead[n], lam[n], obs_flags,
                       obs_scales, obs)  # fmt: skip


def _step_body(action, fin_cmd, steps, xi, x, fins, integral, V_c, current, v_c_n, tau, v_n,
               finite, work, knots, qc, qb, qa, n_wp, end, length, track, ob, rays, beta, dist,
               pooled, r_oa, clearance, scales, terms, obs, reward, stats, flags, lam, ap_int, ap_gains, ahead_d, ahead, obs_flags, obs_scales, active, k,
               M_inv, c):  # fmt: skip
    for n in prange(x.shape[0]):
        if not active[n]:  # finished earlier within a repeated action (v1)
            continue
        if c.residual:  # v1: the action corrects the autopilot's command
            cr, cs = residual_command(n, action, track[n, gd.CHI_ERR], track[n, gd.UPS_ERR],
                                      x[n, 11], x[n, 10], ap_int, ap_gains, c.residual_scale,
                                      c.h)  # fmt: skip
        else:
            cr, cs = action[n, 0], action[n, 1]
        fin_cmd[n, 0] = cr * c.fin_max
        fin_cmd[n, 1] = cs * c.fin_max
        xi_n = xi[n, min(steps[n], xi.shape[1] - 1)]
        vehicle_step(n, x, fins, integral, fin_cmd, V_c, current, xi_n, v_c_n, tau, v_n, finite,
                     c, k, M_inv, work)  # fmt: skip
        steps[n] += 1
        if not finite[n]:  # diverged: no NaN leaves the kernel, the episode ends with a penalty
            for j in range(terms.shape[1]):
                terms[n, j] = 0.0
            terms[n, TERMINAL] = c.penalty
            for j in range(obs.shape[1]):
                obs[n, j] = 0.0
            reward[n] = c.penalty
            stats[n, RETURN] += c.penalty
            flags[n, SUCCESS] = False
            flags[n, TERMINATED] = True
            flags[n, TRUNCATED] = False
            continue
        track_one(n, knots, qc, qb, qa, n_wp, end, x, v_n, c.back, c.ahead, c.spacing,
                  c.lookahead, track)  # fmt: skip
        clearance[n] = obstacle_clearance(ob, n, x[n, 0], x[n, 1], x[n, 2])
        if steps[n] % c.period == 0:
            _sense(n, x, ob, rays, beta, c, dist, pooled, r_oa)
        e, hv = track[n, gd.E], track[n, gd.H]
        reward_terms_one(n, lam[n], c.c_chi, c.c_ups, c.c_phi, c.c_p, c.c_dr, c.c_ds,
                         track[n, gd.CHI_ERR], track[n, gd.UPS_ERR], r_oa[n], x[n, 3], x[n, 9],
                         fins[n, 0] / c.fin_max, fins[n, 1] / c.fin_max, terms)  # fmt: skip
        terms[n, CROSS_TRACK] = (cross_track_reward(lam[n], c.c_track, c.track_sigma, e, hv)
                                 if c.c_track != 0.0 else 0.0)  # fmt: skip
        observe_one(n, x, track[n, gd.CHI_ERR], track[n, gd.UPS_ERR], v_c_n, pooled, scales, obs)
        if c.n_extra > 0:
            _observe_extras(n, track, fins, knots, qc, qb, qa, n_wp, length, lam, ahead_d, ahead,
                            obs_flags, obs_scales, obs, c)  # fmt: skip
        # Episode rules (spec §7)
        collision = clearance[n] < c.safety_radius
        terms[n, TERMINAL] = c.penalty if collision and not flags[n, COLLIDED] else 0.0
        flags[n, COLLIDED] |= collision
        success = track[n, gd.DIST_END] < c.success_radius and not flags[n, COLLIDED]
        end_of_path = track[n, gd.U] >= length[n] - c.end_margin
        if success:  # v1's arrival term (zero in v0)
            terms[n, ARRIVAL] = c.success_bonus
        elif end_of_path:
            terms[n, ARRIVAL] = c.c_miss * track[n, gd.DIST_END]
        else:
            terms[n, ARRIVAL] = 0.0
        r = 0.0
        for j in range(terms.shape[1]):
            r += terms[n, j]
        reward[n] = r
        stats[n, RETURN] += r
        stats[n, SHAPED] += r - terms[n, TERMINAL]
        stats[n, ERR_SUM] += math.sqrt(e * e + hv * hv)
        stats[n, IAE_E] += abs(e) * c.h
        stats[n, IAE_H] += abs(hv) * c.h
        stats[n, EFFORT] += (fins[n, 0] ** 2 + fins[n, 1] ** 2) / c.fin_max**2 * c.h
        stats[n, MIN_CLEARANCE] = min(stats[n, MIN_CLEARANCE], clearance[n])
        term = success or end_of_path
        term = term or (collision and c.collision_terminates)
        flags[n, SUCCESS] = success
        flags[n, TERMINATED] = term
        flags[n, TRUNCATED] = not term and (steps[n] >= c.max_steps
                                            or stats[n, SHAPED] < c.reward_floor)  # fmt: skip


# The same body compiled twice: threads pay off only for larger batches.
_step_parallel = njit(cache=True, parallel=True)(_step_body)
_step_serial = njit(cache=True)(_step_body)
PARALLEL_MIN_ENVS = 16


@njit(cache=True)
def _refresh(n, x, track, v_c_n, ob, rays, beta, dist, pooled, r_oa,
             clearance, scales, fins, knots, qc, qb, qa, n_wp, length, lam, ahead_d, ahead,
             obs_flags, obs_scales, obs, c):  # fmt: skip
    """Sensing and observation of vehicle n right after a reset (the first scan, spec §4)."""
    clearance[n] = obstacle_clearance(ob, n, x[n, 0], x[n, 1], x[n, 2])
    _sense(n, x, ob, rays, beta, c, dist, pooled, r_oa)
    observe_one(n, x, track[n, gd.CHI_ERR], track[n, gd.UPS_ERR], v_c_n, pooled, scales, obs)
    if c.n_extra > 0:
        _observe_extras(n, track, fins, knots, qc, qb, qa, n_wp, length, lam, ahead_d, ahead,
                        obs_flags, obs_scales, obs, c)  # fmt: skip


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
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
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
        p = self.sim.model.params
        ob, act = cfg.observation, cfg.action
        pr, pc = s.pooled_shape
        self.obs_names = obs_names(cfg)
        self.consts = EnvConsts(
            h=cfg.h, a_fin=self.sim.a_fin, fin_max=p.fin_max, thrust_max=p.thrust_max,
            u_d=cfg.speed.u_d, K_p=cfg.speed.K_p, K_i=cfg.speed.K_i,
            e_scale=cfg.speed.error_scale, back=SEARCH_BACK, ahead=SEARCH_AHEAD,
            spacing=SEARCH_SPACING, lookahead=cfg.lookahead, range_m=s.range_m, pool=s.pool,
            period=s.update_period_steps, gamma_c=r.gamma_c, eps_c=r.eps_c,
            beta_sum=float(self.beta.sum()), lambda_r=r.lambda_r, c_chi=r.c_chi,
            c_ups=r.c_upsilon, c_phi=r.c_phi, c_p=r.c_p, c_dr=r.c_delta_r, c_ds=r.c_delta_s,
            success_radius=ep.success_radius, end_margin=ep.end_of_path_margin,
            safety_radius=ep.safety_radius, reward_floor=ep.reward_floor,
            max_steps=ep.max_steps, collision_terminates=ep.collision_terminates,
            penalty=ep.collision_penalty, residual=act.residual,
            residual_scale=act.residual_scale, c_track=r.c_track, track_sigma=r.track_sigma,
            success_bonus=r.success_bonus, c_miss=r.c_miss, n_sonar=pr * pc,
            n_extra=len(ob.extra_names()),
        )  # fmt: skip
        self.lam = np.full(N, r.lambda_r)
        self.ap_int = np.zeros((N, 2))
        self.ap_gains = act.gain_array()
        self.ahead_d = np.asarray(ob.path_ahead, dtype=np.float64)
        self.ahead = np.zeros((N, len(ob.path_ahead), 2))
        self.obs_flags = np.array([ob.track_errors, ob.distance_to_end, ob.fins, ob.lambda_r],
                                  dtype=np.int64)  # fmt: skip
        self.obs_scales = np.array([ob.track_error_scale, ob.distance_scale])
        self.obstacles = ObstacleBatch.empty(N, self.source.max_obstacles)
        self.dist = np.full((N, s.n_rows, s.n_cols), s.range_m)
        self.pooled = np.zeros((N, pr, pc))
        self.obs_dim = len(self.obs_names)
        self.obs = np.zeros((N, self.obs_dim), dtype=np.float32)
        self.scales = cfg.observation.scales()
        self.r_oa = np.zeros(N)
        self.clearance = np.full(N, np.inf)
        self.terms = np.zeros((N, len(REWARD_TERMS)))
        self.steps = np.zeros(N, dtype=np.int64)
        # Current-speed noise, drawn per episode from the env's generator (one column per step)
        self.xi = np.zeros((N, ep.max_steps if self.source.has_noisy_current else 1))
        # Episode bookkeeping: accumulators (columns RETURN ...) and flags (COLLIDED ...)
        self.reward = np.zeros(N)
        self.stats = np.zeros((N, 7))
        self.flags = np.zeros((N, 4), dtype=np.bool_)
        self.t_start = np.zeros(N)
        self.scenarios: list[Scenario | None] = [None] * N
        self.rngs: list[np.random.Generator | None] = [None] * N
        self._parallel = N >= PARALLEL_MIN_ENVS
        self._cmd = np.zeros((N, 2))
        self._fin_cmd = np.zeros((N, 2))
        self._active = np.ones(N, dtype=np.bool_)
        self.repeat = cfg.action.repeat
        self._sum_reward = np.zeros(N)  # sums over a repeated action
        self._sum_terms = np.zeros_like(self.terms)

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
        self.sim.reset(i, sc.x0, sc.path, sc.current, sc.current_params)
        self.obstacles = set_obstacles(self.obstacles, i, sc.obstacle_centers, sc.obstacle_radii,
                                       sc.cylinders)  # fmt: skip
        if sc.current_params is not None and sc.current_params.sigma > 0:
            self.xi[i] = rng.standard_normal(self.xi.shape[1])
        lr = self.config.reward.lambda_r_range
        if lr:  # v1: a lambda-conditioned policy sees a new trade-off every episode
            self.lam[i] = rng.uniform(lr[0], lr[1])
        self.ap_int[i] = 0.0
        self.steps[i] = 0
        self.terms[i] = 0.0
        self.stats[i] = 0.0
        self.flags[i] = False
        self.t_start[i] = time.perf_counter()
        sim = self.sim
        pb = sim.paths
        _refresh(i, sim.x, sim.track, sim.v_c_n, self.obstacles, self.rays,
                 self.beta, self.dist, self.pooled, self.r_oa, self.clearance, self.scales,
                 sim.fins, pb.knots, pb.qc, pb.qb, pb.qa, pb.n, pb.length, self.lam,
                 self.ahead_d, self.ahead, self.obs_flags, self.obs_scales, self.obs,
                 self.consts)  # fmt: skip
        self.stats[i, MIN_CLEARANCE] = self.clearance[i]

    # ----------------------------------------------------------------------------------------
    def check_actions(self, actions) -> np.ndarray:
        """(N, 2) finite actions, clipped to [-1, 1]; anything else is a ValueError."""
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 2):
            raise ValueError(f"actions must have shape ({self.num_envs}, 2), got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError("actions contain NaN or inf")
        return np.clip(a, -1.0, 1.0, out=self._cmd)

    def _step_once(self, actions):
        a = self.check_actions(actions)
        sim = self.sim
        pb = sim.paths
        kernel = _step_parallel if self._parallel else _step_serial
        kernel(a, self._fin_cmd, self.steps, self.xi, sim.x, sim.fins, sim.integral, sim.V_c,
               sim.current, sim.v_c_n, sim.tau, sim.v_n, sim.finite, sim._work, pb.knots, pb.qc,
               pb.qb, pb.qa, pb.n, pb.end, pb.length, sim.track, self.obstacles, self.rays,
               self.beta, self.dist, self.pooled, self.r_oa, self.clearance, self.scales, self.terms, self.obs, self.reward, self.stats,
               self.flags, self.lam, self.ap_int, self.ap_gains, self.ahead_d, self.ahead,
               self.obs_flags, self.obs_scales, self._active, sim.model.coef, sim.model.M_inv,
               self.consts)  # fmt: skip
        return self.obs, self.reward, self.flags[:, TERMINATED], self.flags[:, TRUNCATED]

    def step(self, actions):
        """One decision: the action held for `action.repeat` steps of h (v0: one step); the
        reward and its terms are summed over them, and an env that finishes stops there."""
        if self.repeat == 1:
            return self._step_once(actions)
        a = self.check_actions(actions).copy()
        reward, terms = self._sum_reward, self._sum_terms
        reward[:] = 0.0
        terms[:] = 0.0
        self._active[:] = True
        for _ in range(self.repeat):
            self._step_once(a)
            act = self._active
            reward[act] += self.reward[act]
            terms[act] += self.terms[act]
            done = self.flags[:, TERMINATED] | self.flags[:, TRUNCATED]
            act &= ~done
            if not act.any():
                break
        self._active[:] = True
        self.reward[:] = reward
        self.terms[:] = terms
        return self.obs, self.reward, self.flags[:, TERMINATED], self.flags[:, TRUNCATED]

    # ----------------------------------------------------------------------------------------
    def info(self, i: int, done: bool = False) -> dict:
        """Info dict of env i (after a step or a reset); with `done`, the episode summary."""
        sim = self.sim
        tr = sim.track[i]
        finite = bool(sim.finite[i])
        success = bool(self.flags[i, SUCCESS])
        collided = bool(self.flags[i, COLLIDED])
        info = {
            "success": success,
            "collision": collided,
            "diverged": not finite,
            "cross_track_error": float(tr[gd.E]) if finite else 0.0,
            "vertical_track_error": float(tr[gd.H]) if finite else 0.0,
            "progress": float(tr[gd.U]) if finite else 0.0,
            "path_length": float(sim.paths.length[i]),
            "distance_to_end": float(tr[gd.DIST_END]) if finite else math.inf,
            "min_clearance": float(self.clearance[i]),
            "state": np.nan_to_num(sim.x[i].copy()),
            "current_ned": sim.v_c_n[i].copy(),
            "reward_terms": dict(zip(REWARD_TERMS, self.terms[i].tolist(), strict=True)),
            "lambda_r": float(self.lam[i]),
            "step": int(self.steps[i]),
        }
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
                "time_s": self.steps[i] * self.consts.h,
                "mean_tracking_error_m": float(self.stats[i, ERR_SUM] / n),
                "iae_cross_track_m_s": float(self.stats[i, IAE_E]),
                "iae_vertical_track_m_s": float(self.stats[i, IAE_H]),
                "min_clearance_m": float(self.stats[i, MIN_CLEARANCE]),
                "control_effort": float(self.stats[i, EFFORT]),
                "progress_fraction": float(tr[gd.U] / sim.paths.length[i]) if finite else 0.0,
                "final_distance_m": float(tr[gd.DIST_END]) if finite else math.inf,
            }
        return info

    def end_reason(self, i: int) -> str:
        ep, sim = self.config.episode, self.sim
        if not sim.finite[i]:
            return "diverged"
        if self.flags[i, COLLIDED] and ep.collision_terminates:
            return "collision"
        tr = sim.track[i]
        if self.flags[i, SUCCESS]:
            return "success"
        if tr[gd.U] >= sim.paths.length[i] - ep.end_of_path_margin:
            return "end_of_path"
        if self.stats[i, SHAPED] < ep.reward_floor:
            return "reward_floor"
        if self.steps[i] >= ep.max_steps:
            return "time_limit"
        return "running"
