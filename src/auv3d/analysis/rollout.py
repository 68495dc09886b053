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
from auv3d.sim.simulator import Simulator
from auv3d.world.obstacles import Cylinders
from auv3d.world.scenarios import Scenario

__all__ = ["Rollout", "run_autopilot"]

SUCCESS_RADIUS = 1.0  # [m] final distance to the last waypoint (spec §7)
END_OF_PATH_MARGIN = 0.5  # [m] of path parameter before the end (spec §7)
MAX_STEPS = 4000  # time limit (spec §7)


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
    reward: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (T+1,) (row 0: zero)
    reward_terms: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))  # (T+1, 7)
    sonar: np.ndarray = field(default_factory=lambda: np.zeros((0, 15, 15)))  # (K, R, C) [m]
    sonar_t: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (K,) scan times [s]
    meta: dict = field(default_factory=dict)

    @staticmethod
    def obstacle_arrays(scenario: Scenario) -> dict:
        """The obstacle fields of a rollout of `scenario` (copies), as keyword arguments."""
        cyl = scenario.cylinders
        return {
            "obstacle_centers": scenario.obstacle_centers.copy(),
            "obstacle_radii": scenario.obstacle_radii.copy(),
            "cylinder_center": cyl.center.copy(),
            "cylinder_axis": cyl.axis.copy(),
            "cylinder_radius": cyl.radius.copy(),
            "cylinder_length": cyl.length.copy(),
        }

    @property
    def cylinders(self) -> Cylinders:
        """The capped cylinders of the scene (files written before cylinders existed: none)."""
        return Cylinders(self.cylinder_center.reshape(-1, 3), self.cylinder_axis.reshape(-1, 3),
                         self.cylinder_radius, self.cylinder_length)  # fmt: skip

    @property
    def tracking_error(self) -> np.ndarray:
        """3D tracking error sqrt(e^2 + h^2) [m] per sample."""
        return np.hypot(self.track[:, gd.E], self.track[:, gd.H])

    def summary(self) -> dict:
        err = self.tracking_error[1:]
        return {
            "success": bool(self.meta.get("success", False)),
            "end_reason": self.meta.get("end_reason", "unknown"),
            "mean_tracking_error_m": float(err.mean()) if err.size else math.nan,
            "max_tracking_error_m": float(err.max()) if err.size else math.nan,
            "time_s": float(self.t[-1]),
            "final_distance_m": float(self.track[-1, gd.DIST_END]),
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
            with np.load(path, allow_pickle=False) as f:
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


def run_autopilot(
    scenario: Scenario, gains: AutopilotGains | None = None, max_steps: int = MAX_STEPS
) -> Rollout:
    """Fly `scenario` with the LOS+PID autopilot until success, end of path, divergence or the
    time limit; return the recorded episode.

    Note: this loop has no collision check of its own (it flies through obstacles, spheres and
    cylinders alike, and records them for the plots); the shared episode rule is to replace
    these end conditions."""
    sim = Simulator([scenario.path])
    sim.reset(0, scenario.x0, current=scenario.current, current_params=scenario.current_params)
    autopilot = LOSAutopilot(1, gains, h=sim.h)
    rng = np.random.default_rng(0)  # only used by a Gauss-Markov current
    fin_max = sim.model.params.fin_max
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
    reason = "time_limit"
    wall = time.perf_counter()
    for _ in range(max_steps):
        tr = sim.track[0]
        action = autopilot(tr[gd.CHI_ERR : gd.CHI_ERR + 1], tr[gd.UPS_ERR : gd.UPS_ERR + 1],
                           sim.x[:, 11], sim.x[:, 10])  # fmt: skip
        xi = rng.standard_normal(1) if scenario.current_params is not None else None
        sim.step(action * fin_max, xi)
        if not sim.finite[0]:
            reason = "diverged"
            break
        record(action[0])
        tr = sim.track[0]
        if tr[gd.DIST_END] < SUCCESS_RADIUS:
            reason = "success"
            break
        if tr[gd.U] >= length - END_OF_PATH_MARGIN:
            reason = "end_of_path"
            break
    n = len(cols["x"])
    return Rollout(
        scenario=scenario.name,
        waypoints=scenario.path.waypoints.copy(),
        t=np.arange(n) * sim.h,
        **Rollout.obstacle_arrays(scenario),
        meta={
            "controller": "autopilot",
            "success": reason == "success",
            "end_reason": reason,
            "h": sim.h,
            "wall_time_s": time.perf_counter() - wall,
        },
        **{k: np.asarray(v, dtype=np.float64) for k, v in cols.items()},
    )
