"""Traps: seeded dead ends and other local minima for a reactive controller (issue 23).

A trap is a concave obstacle set that the path runs into, with the goal beyond it: a vehicle
that only steers away from what its sonar sees now can fly into it and find no way on. The
way out is back out of the opening and around (or over, or under). Shapes, in a local frame
whose x axis points along the path into the trap (the opening faces the start):

* ``shell``: the closed half-shell of model §8 (`deadend_shell`'s construction), radius
  R ~ U(12, 30) m, no gap a 1 m safety sphere fits through;
* ``bowl``: a partial half-shell, a spherical cap of half-angle U(45, 70) deg: shallower, the
  rim is nearer the path;
* ``u_wall``: a U of vertical pillars (capped cylinders, overlapping, no gap): a back wall
  across the path and two side walls along it, U(20, 40) m high;
* ``long_wall``: a straight wall of pillars across the path, U(60, 100) m wide and
  U(30, 50) m high, without a gap: a long detour;
* held out (never in training, `HELDOUT_KINDS`): ``box_canyon``, a deep U of tall pillars with
  a roof of horizontal pipes, open only towards the start and below; ``v_wedge``, two walls
  meeting in a point on the path, the V open towards the start.

Every trap is tilted from the path by up to `TrapConfig.max_tilt_deg` in azimuth and
elevation and offset sideways by up to `TrapConfig.max_offset_fraction` of its half-width,
and sits at u ~ U(u_lo, u_hi) x L on a random path of `TrapConfig.n_waypoints` waypoints.

Scenario names (accepted wherever a scenario name is, through `ScenarioSource`):

* ``traps``: a training trap of a random training kind on a random path (v1 training level);
* ``trapmix``: with probability `TrapConfig.mix_fraction` a ``traps`` episode, else an
  episode of a random obstacle level (intermediate ... expert): the level to fine-tune on
  without forgetting the others;
* ``heldout_traps``: the held-out kinds only (evaluation);
* ``deadend_random``: model §8's dead end (`deadend`) with the start position and heading
  perturbed per episode (evaluation; the issue's escape-rate test).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from auv3d.world.obstacles import Cylinders, check_cylinders
from auv3d.world.path import QPMIPath, random_waypoints
from auv3d.world.scenarios import (
    LEVELS,
    STRAIGHT_WAYPOINTS,
    Scenario,
    ScenarioConfig,
    deadend_shell,
    random_scenario,
    start_state,
)

__all__ = [
    "HELDOUT_KINDS",
    "TRAINING_KINDS",
    "TRAP_SCENARIOS",
    "TrapConfig",
    "TrapSource",
    "build_trap",
    "deadend_random",
    "trap_scenario",
]

TRAINING_KINDS = ("shell", "bowl", "u_wall", "long_wall")
HELDOUT_KINDS = ("box_canyon", "v_wedge")
PILLAR_RADIUS = 2.0  # [m] pillars of the walls
PILLAR_SPACING = 3.5  # [m] centre to centre: the surfaces overlap by 0.5 m, no gap


@dataclass(frozen=True)
class TrapConfig:
    """Numbers of the trap scenarios (defaults used by every trap scenario name)."""

    n_waypoints: int = 5
    """Waypoints of a trap episode's random path (50 m apart, as the levels')."""
    max_angle_deg: float = 20.0
    """Largest path azimuth and elevation [deg] (gentler than the levels' 45: the path should
    run into the trap's opening, not turn away before it)."""
    u_lo: float = 0.35
    u_hi: float = 0.5
    """The trap's entrance sits at u ~ U(u_lo, u_hi) L on the path."""
    radius_min: float = 12.0
    radius_max: float = 30.0
    """Shell and bowl radius R [m]."""
    max_tilt_deg: float = 25.0
    """Largest tilt of the trap's axis from the path tangent, in azimuth and elevation [deg]."""
    max_offset_fraction: float = 0.3
    """Largest sideways offset of the trap's axis from the path, as a fraction of its
    half-width (the path still runs into the opening)."""
    mix_fraction: float = 0.5
    """``trapmix``: share of episodes that are ``traps`` episodes."""
    start_jitter_m: float = 5.0
    """``deadend_random``: start position offsets, x ~ -U(0, 2 s), y, z ~ U(-s, s) [m]."""
    heading_jitter_deg: float = 20.0
    """``deadend_random``: start yaw ~ U(-j, j), pitch ~ U(-j/2, j/2) [deg]."""

    def __post_init__(self) -> None:
        if not 3 <= self.n_waypoints <= 20:
            raise ValueError(f"n_waypoints must be in [3, 20], got {self.n_waypoints}")
        if not 0 < self.u_lo <= self.u_hi < 0.8:
            raise ValueError("need 0 < u_lo <= u_hi < 0.8")
        if not 0 < self.radius_min <= self.radius_max <= 50:
            raise ValueError("need 0 < radius_min <= radius_max <= 50 m")
        for name, top in (("max_angle_deg", 45.0), ("max_tilt_deg", 60.0),
                          ("max_offset_fraction", 0.8), ("mix_fraction", 1.0),
                          ("start_jitter_m", 10.0), ("heading_jitter_deg", 60.0)):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and 0 <= v <= top):
                raise ValueError(f"{name} must be in [0, {top:g}], got {v!r}")


# --------------------------------------------------------------------------------------------
# Shapes in the trap's local frame: x into the trap, y to starboard, z down
# --------------------------------------------------------------------------------------------


def _pillar_line(p0, p1, height: float, axis=(0.0, 0.0, 1.0)):
    """Pillars of radius PILLAR_RADIUS from p0 to p1 (local, in the x-y plane), at most
    PILLAR_SPACING apart: (centers (K, 3), axes (K, 3), radii, lengths)."""
    p0, p1 = np.array([*p0, 0.0][:3], float), np.array([*p1, 0.0][:3], float)
    n = max(int(math.ceil(np.linalg.norm(p1 - p0) / PILLAR_SPACING)), 1) + 1
    c = p0 + np.linspace(0.0, 1.0, n)[:, None] * (p1 - p0)
    return c, np.tile(axis, (n, 1)), np.full(n, PILLAR_RADIUS), np.full(n, height)


def _cat(*parts):
    return tuple(np.concatenate([p[k] for p in parts]) for k in range(4))


def _shell_local(R: float, cap_deg: float = 90.0):
    """Spheres of a half-shell of radius R centred at the origin, open towards -x, covering
    polar angles up to cap_deg from +x (90: the closed half-shell of model §8). The grid and
    sphere radius follow `deadend_shell`: no 1 m safety sphere passes."""
    if cap_deg >= 90.0:
        c, r = deadend_shell(R)
        return c - np.array([30.0, 0.0, 0.0]), r
    n = 11
    ang = np.radians(np.linspace(-cap_deg, cap_deg, n))
    centers = [(R * math.cos(a) * math.cos(b), R * math.cos(a) * math.sin(b), -R * math.sin(a))
               for a in ang for b in ang]  # fmt: skip
    delta = math.radians(2 * cap_deg / (n - 1))
    # keep the cap round: drop the grid's corners beyond the cap's polar angle
    c = np.array(centers)
    polar = np.degrees(np.arccos(np.clip(c[:, 0] / R, -1, 1)))
    c = c[polar <= cap_deg + 1e-9]
    return c, np.full(len(c), R * delta / math.sqrt(2.0))


def build_trap(kind: str, rng: np.random.Generator, cfg: TrapConfig):
    """One trap of `kind` in its local frame: (sphere centres, radii, cylinder arrays or
    None, depth [m] from the opening to the back, half-width [m]). The opening is at x = 0."""
    if kind in ("shell", "bowl"):
        R = rng.uniform(cfg.radius_min, cfg.radius_max)
        cap = 90.0 if kind == "shell" else rng.uniform(45.0, 70.0)
        c, r = _shell_local(R, cap)
        # the opening's plane at x = 0 for the shell; the bowl's rim at R cos(cap)
        x0 = 0.0 if kind == "shell" else R * math.cos(math.radians(cap))
        c = c - np.array([x0, 0.0, 0.0])
        return c, r, None, R - x0, R * (1.0 if kind == "shell" else math.sin(math.radians(cap)))
    if kind == "u_wall":
        W, D, H = rng.uniform(24.0, 40.0), rng.uniform(12.0, 25.0), rng.uniform(20.0, 40.0)
        cyl = _cat(_pillar_line((D, -W / 2), (D, W / 2), H),
                   _pillar_line((0.0, -W / 2), (D - PILLAR_SPACING, -W / 2), H),
                   _pillar_line((0.0, W / 2), (D - PILLAR_SPACING, W / 2), H))  # fmt: skip
        return np.zeros((0, 3)), np.zeros(0), cyl, D, W / 2
    if kind == "long_wall":
        W, H, D = rng.uniform(60.0, 100.0), rng.uniform(30.0, 50.0), 10.0
        return np.zeros((0, 3)), np.zeros(0), _pillar_line((D, -W / 2), (D, W / 2), H), D, W / 2
    if kind == "box_canyon":
        W, D, H = rng.uniform(20.0, 30.0), rng.uniform(30.0, 45.0), rng.uniform(40.0, 60.0)
        walls = _cat(_pillar_line((D, -W / 2), (D, W / 2), H),
                     _pillar_line((0.0, -W / 2), (D - PILLAR_SPACING, -W / 2), H),
                     _pillar_line((0.0, W / 2), (D - PILLAR_SPACING, W / 2), H))  # fmt: skip
        # the roof: pipes along x, side by side across the canyon, at the walls' top
        ys = np.arange(-W / 2, W / 2 + 1e-9, PILLAR_SPACING)
        roof = (np.column_stack([np.full(ys.size, D / 2), ys, np.full(ys.size, -H / 2)]),
                np.tile((1.0, 0.0, 0.0), (ys.size, 1)), np.full(ys.size, PILLAR_RADIUS),
                np.full(ys.size, D))  # fmt: skip
        return np.zeros((0, 3)), np.zeros(0), _cat(walls, roof), D, W / 2
    if kind == "v_wedge":
        L, half = rng.uniform(25.0, 40.0), math.radians(rng.uniform(35.0, 50.0))
        H = rng.uniform(30.0, 45.0)
        D = L * math.cos(half)  # the apex, on the axis
        w = L * math.sin(half)
        cyl = _cat(_pillar_line((0.0, -w), (D, 0.0), H), _pillar_line((0.0, w), (D, 0.0), H))
        return np.zeros((0, 3)), np.zeros(0), cyl, D, w
    raise ValueError(f"unknown trap kind {kind!r}; choose from "
                     f"{', '.join(TRAINING_KINDS + HELDOUT_KINDS)}")  # fmt: skip


def _frame(chi: float, ups: float) -> np.ndarray:
    """Columns: the trap's x (azimuth chi, elevation ups; NED, up = -z), y, z axes in {n}."""
    f = np.array([math.cos(ups) * math.cos(chi), math.cos(ups) * math.sin(chi), -math.sin(ups)])
    s = np.array([-math.sin(chi), math.cos(chi), 0.0])
    return np.column_stack([f, s, np.cross(f, s)])


def _place(local, origin, R_nt):
    """A local trap moved to `origin` with axes R_nt: (centres, radii, Cylinders)."""
    c, r, cyl = local[:3]
    centers = origin + c @ R_nt.T
    if cyl is None:
        return centers, r, Cylinders.empty()
    cc, ax, rad, length = cyl
    return centers, r, check_cylinders(origin + cc @ R_nt.T, ax @ R_nt.T, rad, length)


def _clear_of(p, centers, radii, cyl: Cylinders, margin: float) -> bool:
    """Whether point p keeps `margin` of water to every sphere and cylinder (bounding sphere
    of each cylinder: conservative)."""
    if len(radii) and np.min(np.linalg.norm(centers - p, axis=1) - radii) < margin:
        return False
    if cyl.count:
        reach = np.hypot(cyl.radius, cyl.length / 2)
        if np.min(np.linalg.norm(cyl.center - p, axis=1) - reach) < margin:
            return False
    return True


def trap_scenario(kind: str, rng: np.random.Generator, cfg: TrapConfig | None = None,
                  name: str = "traps") -> Scenario:  # fmt: skip
    """A trap of `kind` on a random path (module docstring), named ``<name>/<kind>``; the
    start and the goal keep at least 10 m of water to it (redrawn otherwise)."""
    cfg = cfg or TrapConfig()
    for _ in range(100):
        path = QPMIPath(random_waypoints(rng, cfg.n_waypoints, 50.0, cfg.max_angle_deg,
                                         cfg.max_angle_deg))  # fmt: skip
        local = build_trap(kind, rng, cfg)
        u = rng.uniform(cfg.u_lo, cfg.u_hi) * path.length
        chi, ups = path.direction_angles(u)
        tilt = np.radians(cfg.max_tilt_deg) * rng.uniform(-1, 1, 2)
        R_nt = _frame(chi + tilt[0], ups + tilt[1])
        off = cfg.max_offset_fraction * local[4] * rng.uniform(-1, 1, 2)
        origin = path.position(u) + R_nt[:, 1] * off[0] + R_nt[:, 2] * off[1]
        centers, radii, cyl = _place(local, origin, R_nt)
        start = np.array([-5.0 * rng.uniform(0, 2), *(5.0 * rng.normal(0, 1, 2))])
        if _clear_of(path.waypoints[-1], centers, radii, cyl, 10.0) and _clear_of(
            start, centers, radii, cyl, 10.0
        ):
            return Scenario(f"{name}/{kind}", path, start_state(path, start), centers, radii,
                            cylinders=cyl)  # fmt: skip
    raise RuntimeError(f"no {kind} trap placed in 100 tries")  # not seen with the defaults


def deadend_random(rng: np.random.Generator, cfg: TrapConfig | None = None) -> Scenario:
    """Model §8's dead end (`scenarios.deadend`) with the start perturbed: x ~ -U(0, 2 s),
    y, z ~ U(-s, s) (s = `start_jitter_m`), yaw ~ U(-j, j), pitch ~ U(-j/2, j/2)
    (j = `heading_jitter_deg`); the path, the shell and the goal are the fixed test's."""
    cfg = cfg or TrapConfig()
    s, j = cfg.start_jitter_m, math.radians(cfg.heading_jitter_deg)
    centers, radii = deadend_shell()
    path = QPMIPath(STRAIGHT_WAYPOINTS)
    p0 = np.array([-s * rng.uniform(0, 2), s * rng.uniform(-1, 1), s * rng.uniform(-1, 1)])
    x0 = start_state(path, p0)
    x0[5] += rng.uniform(-j, j)
    x0[4] += rng.uniform(-j / 2, j / 2)
    return Scenario("deadend_random", path, x0, centers, radii)


# --------------------------------------------------------------------------------------------
# Scenario names
# --------------------------------------------------------------------------------------------

OBSTACLE_LEVELS = LEVELS[1:]  # the levels trapmix mixes in


@dataclass(frozen=True)
class TrapSource:
    """What `ScenarioSource` needs of a trap scenario name: a sampler and capacities."""

    sample: Callable
    """(rng, ScenarioConfig, current_params) -> Scenario."""
    max_spheres: int
    max_cylinders: int
    noisy_current: bool = False
    """Whether episodes may carry a Gauss-Markov current (trapmix's expert episodes)."""
    training: bool = True
    """A training level (refused in v0 curricula) rather than an evaluation scenario."""


def _traps(rng, kinds, name, cfg=None):
    return trap_scenario(kinds[int(rng.integers(len(kinds)))], rng, cfg, name)


def _trapmix(rng, sc_cfg: ScenarioConfig, current_params, cfg: TrapConfig | None = None):
    cfg = cfg or TrapConfig()
    if rng.random() < cfg.mix_fraction:
        return _traps(rng, TRAINING_KINDS, "trapmix", cfg)
    level = OBSTACLE_LEVELS[int(rng.integers(len(OBSTACLE_LEVELS)))]
    sc = random_scenario(level, rng, sc_cfg, current_params)
    return Scenario(f"trapmix/{level}", sc.path, sc.x0, sc.obstacle_centers, sc.obstacle_radii,
                    sc.current, sc.current_params, sc.dropped_obstacles)  # fmt: skip


TRAP_SCENARIOS: dict[str, TrapSource] = {
    "traps": TrapSource(lambda rng, c, cp: _traps(rng, TRAINING_KINDS, "traps"), 101, 60),
    "trapmix": TrapSource(_trapmix, 101, 60, noisy_current=True),
    "heldout_traps": TrapSource(
        lambda rng, c, cp: _traps(rng, HELDOUT_KINDS, "heldout_traps"), 0, 60, training=False
    ),  # fmt: skip
    "deadend_random": TrapSource(lambda rng, c, cp: deadend_random(rng), 101, 0, training=False),
}
"""Trap scenario names -> their sources (module docstring)."""
