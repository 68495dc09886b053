"""Recorded episodes: run a controller on the simulator, keep the histories, save as .npz.

Recording lives here, outside the simulator (the hot path stays free of histories). Files are
plain NumPy archives with no pickled objects (`allow_pickle=False` on load); every figure is
drawn from such a file.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from auv3d.control.autopilot import AutopilotGains, LOSAutopilot
from auv3d.sim import guidance as gd
from auv3d.sim.episode import DIVERGED, END_REASONS, RUNNING, EpisodeConfig, diverged, episode_end
from auv3d.sim.simulator import Simulator
from auv3d.world.obstacles import (
    Cylinders,
    Tracks,
    advance_obstacles,
    clearance,
    obstacle_positions,
    pad_obstacles,
    set_obstacles,
)
from auv3d.world.scenarios import Scenario
from auv3d.world.terrain import Terrain, check_terrain, height_at

__all__ = ["Rollout", "run_autopilot"]


@dataclass
class Rollout:
    """One episode. Arrays are indexed by step k = 0 ... T (T+1 samples, k = 0 the start)."""

    scenario: str
    waypoints: np.ndarray  # (n, 3) [m]
    t: np.ndarray  # (T+1,) [s]
    x: np.ndarray  # (T+1, 12) [eta, nu_r]
    fins: np.ndarray  # (T+1, 2) actual rudder, elevator [rad]
    action: np.ndarray  # (T+1, 2) normalised fin commands in [-1, 1] (row 0: zeros)
    thrust: np.ndarray  # (T+1,) [N]
    v_c_n: np.ndarray  # (T+1, 3) current [m/s]
    track: np.ndarray  # (T+1, 10) guidance, columns guidance.TRACK_FIELDS
    obstacle_centers: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    obstacle_radii: np.ndarray = field(default_factory=lambda: np.zeros(0))
    cylinder_center: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (K, 3) [m]
    cylinder_axis: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (K, 3) unit
    cylinder_radius: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (K,) [m]
    cylinder_length: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (K,) [m]
    # Moving obstacles: the centres above are at t = 0, each moves at its velocity [m/s]
    # (at t = 0) along a straight line or its waypoint track (`Tracks`: rows, points)
    obstacle_velocities: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (M, 3)
    cylinder_velocities: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (K, 3)
    track_rows: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), dtype=np.int64))
    track_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (P, 3)
    # The seabed (auv3d.world.terrain): heights (nx, ny) [m], origin (2,), spacing (2,); empty
    # in open water
    terrain_heights: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    terrain_origin: np.ndarray = field(default_factory=lambda: np.zeros(0))
    terrain_spacing: np.ndarray = field(default_factory=lambda: np.zeros(0))
    reward: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (T+1,) (row 0: zero)
    reward_terms: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))  # (T+1, 7)
    sonar: np.ndarray = field(default_factory=lambda: np.zeros((0, 15, 15)))  # (K, R, C) [m]
    sonar_t: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (K,) scan times [s]
    # With sensor noise on: the state estimate (sensors.navigation MEASURED_NAMES) and the
    # guidance computed from it; empty under exact sensing.
    meas: np.ndarray = field(default_factory=lambda: np.zeros((0, 15)))  # (T+1, 15)
    track_est: np.ndarray = field(default_factory=lambda: np.zeros((0, 10)))  # (T+1, 10)
    meta: dict = field(default_factory=dict)

    @staticmethod
    def obstacle_arrays(scenario: Scenario) -> dict:
        """The obstacle fields of a rollout of `scenario` (copies), as keyword arguments."""
        cyl, ter = scenario.cylinders, scenario.terrain
        v_s, v_c = scenario.obstacle_velocities, scenario.cylinder_velocities
        out = {
            "obstacle_centers": scenario.obstacle_centers.copy(),
            "obstacle_radii": scenario.obstacle_radii.copy(),
            "cylinder_center": cyl.center.copy(),
            "cylinder_axis": cyl.axis.copy(),
            "cylinder_radius": cyl.radius.copy(),
            "cylinder_length": cyl.length.copy(),
        }
        if v_s is not None or v_c is not None:
            m, k = len(scenario.obstacle_radii), cyl.count
            out["obstacle_velocities"] = np.zeros((m, 3)) if v_s is None else np.array(v_s, float)
            out["cylinder_velocities"] = np.zeros((k, 3)) if v_c is None else np.array(v_c, float)
        if scenario.tracks is not None:
            out["track_rows"] = scenario.tracks.rows.copy()
            out["track_points"] = scenario.tracks.points.copy()
        if ter is not None:
            out["terrain_heights"] = ter.heights.copy()
            out["terrain_origin"] = ter.origin.copy()
            out["terrain_spacing"] = ter.spacing.copy()
        return out

    @property
    def cylinders(self) -> Cylinders:
        """The capped cylinders of the scene (files written before cylinders existed: none)."""
        return Cylinders(self.cylinder_center.reshape(-1, 3), self.cylinder_axis.reshape(-1, 3),
                         self.cylinder_radius, self.cylinder_length)  # fmt: skip

    @property
    def terrain(self) -> Terrain | None:
        """The seabed, or None in open water."""
        if self.terrain_heights.size == 0:
            return None
        return check_terrain(self.terrain_heights, self.terrain_origin, self.terrain_spacing,
                             "rollout terrain")  # fmt: skip

    @property
    def moving(self) -> bool:
        """Whether any obstacle moves."""
        return bool(self.obstacle_velocities.any() or self.cylinder_velocities.any())

    @property
    def tracks(self) -> Tracks | None:
        """The movers' waypoint tracks, or None."""
        if not self.track_rows.size:
            return None
        return Tracks(self.track_rows, self.track_points)

    def obstacles_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(sphere centres (M, 3), cylinder centres (K, 3)) [m] at time t [s]."""
        return obstacle_positions(self.obstacle_centers, self.obstacle_velocities,
                                  self.cylinder_center, self.cylinder_velocities, self.tracks,
                                  t)  # fmt: skip

    def altitude(self) -> np.ndarray:
        """Height [m] of the vehicle above the seabed straight below it, per sample (NaN
        outside the map); empty in open water."""
        ter = self.terrain
        if ter is None:
            return np.zeros(0)
        return height_at(ter, self.x[:, 0], self.x[:, 1]) - self.x[:, 2]

    @property
    def tracking_error(self) -> np.ndarray:
        """3D tracking error sqrt(e^2 + h^2) [m] per sample."""
        return np.hypot(self.track[:, gd.E], self.track[:, gd.H])

    def summary(self) -> dict:
        err = self.tracking_error[1:]
        extra = {}
        alt, a_cmd = self.altitude()[1:], self.meta.get("altitude")
        if alt.size and a_cmd is not None:  # terrain following: the altitude error
            ae = np.abs(alt - a_cmd)
            extra = {"mean_altitude_error_m": float(np.nanmean(ae)),
                     "max_altitude_error_m": float(np.nanmax(ae)),
                     "min_altitude_m": float(np.nanmin(alt))}  # fmt: skip
        return {
            "success": bool(self.meta.get("success", False)),
            "end_reason": self.meta.get("end_reason", "unknown"),
            "mean_tracking_error_m": float(err.mean()) if err.size else math.nan,
            "max_tracking_error_m": float(err.max()) if err.size else math.nan,
            "time_s": float(self.t[-1]),
            "final_distance_m": float(self.track[-1, gd.DIST_END]),
            **extra,
        }

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {k: v for k, v in self.__dict__.items() if isinstance(v, np.ndarray)}
        meta = {"scenario": self.scenario, "track_fields": gd.TRACK_FIELDS, **self.meta}
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(tmp, meta=np.array(json.dumps(meta)), **arrays)
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Rollout:
        path = Path(path)
        try:
            with path.open("rb") as f:
                magic = f.read(4)
        except FileNotFoundError:
            raise FileNotFoundError(f"rollout file not found: {path}") from None
        if magic != b"PK\x03\x04":  # an .npz is a zip archive; anything else is not ours
            raise ValueError(f"{path}: not a rollout file (not an .npz archive)")
        try:  # our own file handle: np.load leaves its own open when the archive is corrupt
            with path.open("rb") as fh, np.load(fh, allow_pickle=False) as f:
                data = {k: f[k] for k in f.files}
        except FileNotFoundError:
            raise FileNotFoundError(f"rollout file not found: {path}") from None
        except Exception as exc:  # zipfile / format errors from a corrupt file
            raise ValueError(f"{path}: not a readable rollout file ({exc})") from None
        try:
            meta = json.loads(str(data.pop("meta")))
            scenario = meta.pop("scenario")
            meta.pop("track_fields", None)
            return cls(scenario=scenario, meta=meta, **data)
        except (KeyError, TypeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: not a rollout file (missing or bad field: {exc})") from None


def set_moving(batch, scenario: Scenario):
    """Environment 0 of `batch` gets `scenario`'s obstacle velocities and tracks (if any)."""
    if scenario.obstacle_velocities is None and scenario.cylinder_velocities is None:
        return batch
    return set_obstacles(batch, 0, scenario.obstacle_centers, scenario.obstacle_radii,
                         scenario.cylinders, scenario.terrain, 0, scenario.obstacle_velocities,
                         scenario.cylinder_velocities, scenario.tracks)  # fmt: skip


def run_autopilot(scenario: Scenario, gains: AutopilotGains | None = None,
                  episode: EpisodeConfig | None = None) -> Rollout:  # fmt: skip
    """Fly `scenario` with the LOS+PID autopilot until the episode rules (`sim.episode`, the
    env's own) end it; return the recorded episode. The autopilot ignores obstacles, so it ends
    at the first collision (or, with `collision_terminates` off, flies on through)."""
    ep = episode or EpisodeConfig()
    rules = ep.consts()
    sim = Simulator([scenario.path])
    sim.reset(0, scenario.x0, current=scenario.current, current_params=scenario.current_params)
    autopilot = LOSAutopilot(1, gains, h=sim.h)
    rng = np.random.default_rng(0)  # only used by a Gauss-Markov current
    fin_max = sim.model.params.fin_max
    obstacles = pad_obstacles([(scenario.obstacle_centers, scenario.obstacle_radii,
                               scenario.cylinders, scenario.terrain)])  # fmt: skip
    obstacles = set_moving(obstacles, scenario)
    cols = {k: [] for k in ("x", "fins", "action", "thrust", "v_c_n", "track")}

    def record(action):
        cols["x"].append(sim.x[0].copy())
        cols["fins"].append(sim.fins[0].copy())
        cols["action"].append(action)
        cols["thrust"].append(sim.tau[0, 0])
        cols["v_c_n"].append(sim.v_c_n[0].copy())
        cols["track"].append(sim.track[0].copy())

    record(np.zeros(2))
    length = sim.paths.length[0]
    reason, collided, steps = RUNNING, False, 0
    wall = time.perf_counter()
    while reason == RUNNING:
        tr = sim.track[0]
        action = autopilot(tr[gd.CHI_ERR : gd.CHI_ERR + 1], tr[gd.UPS_ERR : gd.UPS_ERR + 1],
                           sim.x[:, 11], sim.x[:, 10])  # fmt: skip
        xi = rng.standard_normal(1) if scenario.current_params is not None else None
        sim.step(action * fin_max, xi)
        steps += 1
        if diverged(sim.x[0], sim.finite[0], rules):
            reason = DIVERGED
            break
        record(action[0])
        tr = sim.track[0]
        advance_obstacles(obstacles, 0, sim.h)
        collided |= clearance(obstacles, 0, *sim.x[0, :3]) < ep.safety_radius
        # The autopilot's return is not the agent's: the reward floor does not apply (0).
        reason = episode_end(False, collided, tr[gd.DIST_END], tr[gd.U], length, steps, 0.0,
                             rules)  # fmt: skip
    reason_name = END_REASONS[reason]
    n = len(cols["x"])
    return Rollout(
        scenario=scenario.name,
        waypoints=scenario.path.waypoints.copy(),
        t=np.arange(n) * sim.h,
        **Rollout.obstacle_arrays(scenario),
        meta={
            "controller": "autopilot",
            "success": reason_name == "success",
            "collision": bool(collided),
            "end_reason": reason_name,
            "h": sim.h,
            "wall_time_s": time.perf_counter() - wall,
            **({} if scenario.altitude is None else {"altitude": scenario.altitude}),
        },
        **{k: np.asarray(v, dtype=np.float64) for k, v in cols.items()},
    )
