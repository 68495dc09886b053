"""Deliberative baseline: an occupancy map from the sonar, A* around what it holds, LOS + PID.

The hybrid the paper's introduction describes (a deliberate planner on top of a reactive
controller), as a baseline for the traps of issue 23:

1. **Map.** A coarse 3D grid (`ReplannerConfig.cell_m`) over the path's bounding box plus a
   margin. Every sonar return (a ray shorter than the range) marks the cell of its end point
   occupied; cells within `hard_m` of an occupied cell are blocked, cells within `soft_m`
   cost extra (`soft_cost` per metre). Unseen cells count as free: the planner is optimistic
   and learns a dead end by looking into it.
2. **Blocked?** After each scan the plan is checked from the vehicle's closest point on it
   `check_m` ahead; if a blocked cell lies on it, the planner re-routes.
3. **Re-route.** A* on the grid (26 neighbours, Euclidean heuristic, admissible) from the
   vehicle to the rejoin point: the first point of the environment's path, beyond the
   blocked stretch, from which the path is free for `rejoin_m` (else the last waypoint); the
   rest of the path follows from there. The cell path is shortened by dropping
   every waypoint that the straight segment around it can skip without touching a blocked
   cell, and becomes a new `QPMIPath` that starts `lead_m` ahead of the vehicle along its
   heading (a vehicle at 1.5 m/s cannot turn on the spot).
4. **Follow.** The LOS guidance of the environment (`sim.guidance.guidance`) on that path and
   the LOS + PID autopilot (`control.autopilot`) give the fin commands; or a learned agent
   follows the plan (the hybrid, `auv3d.analysis.replanning`). Over a learned agent the
   planner leaves the path only for a way that first leads back (`backtrack_m`, `HYBRID`): the
   agent avoids single obstacles itself, and plans around them measured worse than its own.

Pure NumPy and numba: the planner sees what a vehicle would (its navigation's pose and the
sonar's ray distances), never the obstacle list. `auv3d evaluate replanner` flies it
(`auv3d.analysis.evaluate.ReplannerPolicy`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from auv3d.control.autopilot import AutopilotGains, LOSAutopilot
from auv3d.sim.guidance import guidance
from auv3d.vehicle.rotations import Rzyx
from auv3d.world.path import QPMIPath

__all__ = ["HYBRID", "OccupancyGrid", "Replanner", "ReplannerConfig", "astar", "shortcut"]


@dataclass(frozen=True)
class ReplannerConfig:
    """Numbers of the replanner (defaults tuned by hand on `deadend` and `traps`)."""

    cell_m: float = 2.5
    """Grid cell edge [m]."""
    margin_m: float = 60.0
    """Grid extent beyond the bounding box of the path and the start [m]."""
    hard_m: float = 3.5
    """Cells within this of a return are blocked [m] (1 m safety radius + the cell's
    half-diagonal + a margin)."""
    soft_m: float = 7.5
    """Cells within this of a return cost extra [m]."""
    soft_cost: float = 4.0
    """Extra cost per metre through a soft cell (keeps the plan away from walls)."""
    check_m: float = 30.0
    """How far ahead along the plan a blocked cell triggers a re-route [m]."""
    lead_m: float = 4.0
    """The new plan starts this far ahead of the vehicle along its heading [m]."""
    rejoin_m: float = 10.0
    """The plan rejoins the path where it is free for this long beyond the blockage [m]
    (none such: at the goal)."""
    max_cells: int = 4_000_000
    """Largest grid (cells); beyond it the cell edge grows."""
    backtrack_m: float = 0.0
    """Leave the environment's path only for a way around that leads at least this much
    farther from the rejoin point than the vehicle is now [m]: a turn back out of a trap, not
    a swerve around an obstacle. Once on a detour, every re-route is taken. 0: every blocked
    path is re-routed (the baseline); over a learned agent, which avoids single obstacles
    itself, `HYBRID` keeps the planner for traps."""

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            low_ok = value >= 0 if name == "backtrack_m" else value > 0
            if not (isinstance(value, (int, float)) and math.isfinite(value) and low_ok):
                bound = ">= 0" if name == "backtrack_m" else "> 0"
                raise ValueError(f"ReplannerConfig.{name} must be finite and {bound}, "
                                 f"got {value!r}")  # fmt: skip
        if self.soft_m < self.hard_m:
            raise ValueError("ReplannerConfig.soft_m must be >= hard_m")


HYBRID = ReplannerConfig(backtrack_m=7.5)
"""The replanner over a learned follower (`auv3d.analysis.replanning`): it leaves the path
only for a way out that first leads 7.5 m back. Chosen on validation episodes (seeds
5000 + i; experiments/README.md, "Hybrid"): the first way around found led 25-37 m back in the
dead end and up to 6-9 m on the advanced and expert levels; of 0, 5, 7.5, 10 and 15 m, 7.5 m
did best on the training trap kinds (`traps`) of the values that kept every shipped v1
agent's advanced and expert levels at >= 95 % success and <= 2 % collisions."""

# --------------------------------------------------------------------------------------------
# Grid
# --------------------------------------------------------------------------------------------

FREE, SOFT, BLOCKED = 0, 1, 2


def _ball(radius_cells: float) -> np.ndarray:
    """Integer offsets (K, 3) within radius_cells of the origin."""
    r = int(math.ceil(radius_cells))
    g = np.arange(-r, r + 1)
    d = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    return d[(d**2).sum(1) <= radius_cells**2 + 1e-9].astype(np.int64)


@njit(cache=True)
def _mark(state, hits, origin, cell, pts, hard, soft):
    """Mark the cells of points pts (M, 3) hit and grow the blocked / soft regions around each
    newly hit cell; returns how many cells were newly hit."""
    nx, ny, nz = state.shape
    new = 0
    for m in range(pts.shape[0]):
        i = int(math.floor((pts[m, 0] - origin[0]) / cell))
        j = int(math.floor((pts[m, 1] - origin[1]) / cell))
        k = int(math.floor((pts[m, 2] - origin[2]) / cell))
        if i < 0 or j < 0 or k < 0 or i >= nx or j >= ny or k >= nz or hits[i, j, k]:
            continue
        hits[i, j, k] = True
        new += 1
        for q in range(soft.shape[0]):
            a, b, c = i + soft[q, 0], j + soft[q, 1], k + soft[q, 2]
            if 0 <= a < nx and 0 <= b < ny and 0 <= c < nz and state[a, b, c] == 0:
                state[a, b, c] = 1
        for q in range(hard.shape[0]):
            a, b, c = i + hard[q, 0], j + hard[q, 1], k + hard[q, 2]
            if 0 <= a < nx and 0 <= b < ny and 0 <= c < nz:
                state[a, b, c] = 2
    return new


class OccupancyGrid:
    """A 3D grid of FREE / SOFT / BLOCKED cells over a box (NED, metres)."""

    def __init__(self, lo, hi, cfg: ReplannerConfig | None = None) -> None:
        self.cfg = cfg = cfg or ReplannerConfig()
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(hi > lo):
            raise ValueError(f"grid box needs lo < hi, (3,) each; got {lo} and {hi}")
        cell = cfg.cell_m
        while np.prod(np.ceil((hi - lo) / cell)) > cfg.max_cells:
            cell *= 1.25
        self.cell = cell
        self.origin = lo
        self.shape = tuple(int(n) for n in np.ceil((hi - lo) / cell))
        self.state = np.zeros(self.shape, dtype=np.uint8)
        self.hits = np.zeros(self.shape, dtype=np.bool_)
        self._hard = _ball(cfg.hard_m / cell)
        self._soft = _ball(cfg.soft_m / cell)

    def index(self, p) -> tuple[int, int, int]:
        """The cell of point p, clipped into the grid."""
        ijk = np.floor((np.asarray(p, float) - self.origin) / self.cell).astype(int)
        return tuple(int(v) for v in np.clip(ijk, 0, np.array(self.shape) - 1))

    def center(self, ijk) -> np.ndarray:
        return self.origin + (np.asarray(ijk, float) + 0.5) * self.cell

    def add_points(self, pts) -> int:
        """Mark the cells of obstacle points (M, 3) [m]; returns the cells newly hit."""
        pts = np.ascontiguousarray(np.asarray(pts, dtype=np.float64).reshape(-1, 3))
        return int(_mark(self.state, self.hits, self.origin, self.cell, pts, self._hard,
                         self._soft))  # fmt: skip

    def blocked(self, p) -> bool:
        return bool(self.state[self.index(p)] == BLOCKED)


# --------------------------------------------------------------------------------------------
# A*
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _heap_push(hk, hv, n, key, val):
    i = n
    hk[i], hv[i] = key, val
    while i > 0:
        parent = (i - 1) // 2
        if hk[parent] <= hk[i]:
            break
        hk[parent], hk[i] = hk[i], hk[parent]
        hv[parent], hv[i] = hv[i], hv[parent]
        i = parent
    return n + 1


@njit(cache=True)
def _heap_pop(hk, hv, n):
    key, val = hk[0], hv[0]
    n -= 1
    hk[0], hv[0] = hk[n], hv[n]
    i = 0
    while True:
        a, b, s = 2 * i + 1, 2 * i + 2, i
        if a < n and hk[a] < hk[s]:
            s = a
        if b < n and hk[b] < hk[s]:
            s = b
        if s == i:
            break
        hk[s], hk[i] = hk[i], hk[s]
        hv[s], hv[i] = hv[i], hv[s]
        i = s
    return key, val, n


@njit(cache=True)
def _astar(state, start, goal, soft_cost, max_expand):
    """Cell path from start to goal (flat indices, goal first) avoiding BLOCKED cells (the
    start cell itself may be blocked); empty if none within max_expand expansions."""
    nx, ny, nz = state.shape
    total = nx * ny * nz
    g = np.full(total, np.inf)
    parent = np.full(total, -1, dtype=np.int64)
    closed = np.zeros(total, dtype=np.bool_)
    cap = min(26 * max_expand, 4 * total) + 27  # lazy deletion: stale entries stay queued
    hk = np.empty(cap)
    hv = np.empty(cap, dtype=np.int64)
    s = (start[0] * ny + start[1]) * nz + start[2]
    t = (goal[0] * ny + goal[1]) * nz + goal[2]
    g[s] = 0.0
    n = _heap_push(hk, hv, 0, 0.0, s)
    expanded = 0
    while n > 0 and expanded < max_expand:
        _, cur, n = _heap_pop(hk, hv, n)
        if closed[cur]:
            continue
        closed[cur] = True
        expanded += 1
        if cur == t or n + 26 > cap:
            break
        ci, rem = cur // (ny * nz), cur % (ny * nz)
        cj, ck = rem // nz, rem % nz
        for di in range(-1, 2):
            for dj in range(-1, 2):
                for dk in range(-1, 2):
                    if di == 0 and dj == 0 and dk == 0:
                        continue
                    a, b, c = ci + di, cj + dj, ck + dk
                    if a < 0 or b < 0 or c < 0 or a >= nx or b >= ny or c >= nz:
                        continue
                    if state[a, b, c] == 2:
                        continue
                    nb = (a * ny + b) * nz + c
                    if closed[nb]:
                        continue
                    step = math.sqrt(di * di + dj * dj + dk * dk)
                    if state[a, b, c] == 1:
                        step *= 1.0 + soft_cost
                    cand = g[cur] + step
                    if cand < g[nb]:
                        g[nb] = cand
                        parent[nb] = cur
                        h = math.sqrt((a - goal[0]) ** 2 + (b - goal[1]) ** 2 + (c - goal[2]) ** 2)
                        n = _heap_push(hk, hv, n, cand + h, nb)
    if parent[t] < 0 and s != t:
        return np.zeros(0, dtype=np.int64)
    out = [t]
    cur = t
    while cur != s:
        cur = parent[cur]
        out.append(cur)
    return np.array(out, dtype=np.int64)


def astar(grid: OccupancyGrid, start, goal, max_expand: int = 2_000_000) -> np.ndarray:
    """Cell centres (K, 3) [m] of the cheapest 26-connected path from the cell of `start` to
    that of `goal` through cells not BLOCKED; (0, 3) if there is none."""
    s, t = np.array(grid.index(start)), np.array(grid.index(goal))
    flat = _astar(grid.state, s, t, grid.cfg.soft_cost, int(max_expand))[::-1]
    ny, nz = grid.shape[1], grid.shape[2]
    ijk = np.column_stack([flat // (ny * nz), (flat % (ny * nz)) // nz, flat % nz])
    return grid.center(ijk) if len(flat) else np.zeros((0, 3))


@njit(cache=True)
def _segment_free(state, origin, cell, a, b):
    """Whether the straight segment a -> b touches no BLOCKED cell (sampled every cell / 4)."""
    d = math.sqrt((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2 + (b[2] - a[2]) ** 2)
    n = int(d / (0.25 * cell)) + 1
    nx, ny, nz = state.shape
    for m in range(n + 1):
        f = m / n
        i = int(math.floor((a[0] + f * (b[0] - a[0]) - origin[0]) / cell))
        j = int(math.floor((a[1] + f * (b[1] - a[1]) - origin[1]) / cell))
        k = int(math.floor((a[2] + f * (b[2] - a[2]) - origin[2]) / cell))
        if 0 <= i < nx and 0 <= j < ny and 0 <= k < nz and state[i, j, k] == 2:
            return False
    return True


def shortcut(grid: OccupancyGrid, pts: np.ndarray) -> np.ndarray:
    """`pts` (K, 3) with every point dropped that a free straight segment can skip (greedy,
    from the first point: the farthest point still in free line of sight is kept next)."""
    if len(pts) <= 2:
        return pts
    out, i = [pts[0]], 0
    while i < len(pts) - 1:
        j = len(pts) - 1
        while j > i + 1 and not _segment_free(grid.state, grid.origin, grid.cell, pts[i], pts[j]):
            j -= 1
        out.append(pts[j])
        i = j
    return np.array(out)


# --------------------------------------------------------------------------------------------
# The controller for one vehicle
# --------------------------------------------------------------------------------------------


def _distinct(pts: np.ndarray, min_gap: float = 1.0) -> np.ndarray:
    keep = [pts[0]]
    for p in pts[1:]:
        if np.linalg.norm(p - keep[-1]) >= min_gap:
            keep.append(p)
    if np.linalg.norm(pts[-1] - keep[-1]) > 0:
        keep[-1] = pts[-1]  # the goal itself stays the last point
    return np.array(keep)


def _as_path(pts: np.ndarray) -> QPMIPath:
    """A `QPMIPath` through pts (at least 2 distinct points: a midpoint is added)."""
    pts = _distinct(pts)
    if len(pts) < 3:
        a, b = pts[0], pts[-1]
        pts = np.array([a, 0.5 * (a + b), b])
    return QPMIPath(pts)


class Replanner:
    """Map, re-route and follow for one vehicle (module docstring).

    `reset(path, p0)` starts an episode on the environment's path; `scan(p, eta, dist,
    rays)` adds a sonar scan taken at pose eta (ray distances (R, C), body-frame unit rays
    (R, C, 3), range) and re-routes if the plan is blocked; `act(eta, nu_r, v_c_n)` gives the
    normalised [rudder, elevator] command."""

    def __init__(self, cfg: ReplannerConfig | None = None, gains: AutopilotGains | None = None,
                 h: float = 0.1, lookahead: float = 3.0) -> None:  # fmt: skip
        self.cfg = cfg or ReplannerConfig()
        self.autopilot = LOSAutopilot(1, gains, h)
        self.lookahead = lookahead
        self.grid: OccupancyGrid | None = None
        self.plan: QPMIPath | None = None
        self.u = 0.0
        self.replans = 0
        self.failed = 0

    def reset(self, path: QPMIPath, p0) -> None:
        pts = np.vstack([path.waypoints, np.asarray(p0, float)[None]])
        m = self.cfg.margin_m
        self.grid = OccupancyGrid(pts.min(0) - m, pts.max(0) + m, self.cfg)
        self.path = path
        self.plan, self.u = path, path.closest(np.asarray(p0, float))
        self.u_path = self.u
        self.autopilot.reset()
        self.replans = self.failed = self.declined = 0
        self._declined = False  # the last re-route was declined and the map has not grown

    def scan(self, eta, dist, rays, range_m: float) -> bool:
        """Add one scan; returns whether the plan was re-routed."""
        eta = np.asarray(eta, float)
        hit = dist < range_m * (1 - 1e-9)
        if not hit.any():
            return False
        R = Rzyx(*eta[3:6])
        pts = eta[:3] + (rays[hit] * dist[hit][:, None]) @ R.T
        if self.grid.add_points(pts):
            self._declined = False
        if self._declined or not self._plan_blocked(eta[:3]):
            return False  # (a declined detour is not searched again until the map grows)
        return self.replan(eta)

    def _plan_blocked(self, p) -> bool:
        g = self.grid
        self.u = self.plan.closest(p, self.u)
        us = np.arange(self.u, min(self.u + self.cfg.check_m, self.plan.length), 0.5 * g.cell)
        return any(g.blocked(q) for q in self.plan.position(us)) if len(us) else False

    def _rejoin(self, p) -> float:
        """Path parameter where the plan rejoins the environment's path (see `rejoin_m`)."""
        path, g = self.path, self.grid
        self.u_path = u0 = path.closest(p, self.u_path)
        step = 0.5 * g.cell
        us = np.arange(u0, path.length, step)
        blk = np.array([g.blocked(q) for q in path.position(us)]) if len(us) else np.zeros(0)
        if not blk.any():
            return path.length
        need = int(math.ceil(self.cfg.rejoin_m / step))
        run = 0
        for k in range(int(np.argmax(blk)), len(us)):
            run = 0 if blk[k] else run + 1
            if run >= need:
                return float(us[k - need // 2])
        return path.length

    def replan(self, eta) -> bool:
        g, p = self.grid, np.asarray(eta[:3], float)
        heading = Rzyx(*eta[3:6])[:, 0]
        start = p + self.cfg.lead_m * heading
        if g.blocked(start):
            start = p
        u_r, path = self._rejoin(p), self.path
        target = path.position(u_r)
        cells = astar(g, start, target)
        if not len(cells):
            self.failed += 1
            return False
        rest = path.position(np.append(np.arange(u_r, path.length, 10.0)[1:], path.length))
        pts = shortcut(g, np.vstack([start, cells[1:-1], target]))
        pts = np.vstack([p, pts]) if np.linalg.norm(start - p) > 0 else pts
        away = np.linalg.norm(pts - target, axis=1)  # the corners are the farthest points
        if self.plan is path and away.max() - away[0] < self.cfg.backtrack_m:
            self.declined += 1  # a way around that the follower takes itself
            self._declined = True
            return False
        self.plan = _as_path(np.vstack([pts, rest]) if u_r < path.length else pts)
        self.u = 0.0
        self.replans += 1
        return True

    def act(self, eta, nu_r, v_c_n) -> np.ndarray:
        """[rudder, elevator] in [-1, 1] from the LOS errors on the plan."""
        eta, nu_r = np.asarray(eta, float), np.asarray(nu_r, float)
        v_n = Rzyx(*eta[3:6]) @ nu_r[:3] + np.asarray(v_c_n, float)
        gd = guidance(self.plan, eta[:3], v_n, self.u, self.lookahead)
        self.u = gd.u
        a = self.autopilot(np.array([gd.chi_err]), np.array([gd.upsilon_err]),
                           np.array([nu_r[5]]), np.array([nu_r[4]]))  # fmt: skip
        return a[0]
