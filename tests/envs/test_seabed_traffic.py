"""The env over the seabed and among moving obstacles: collisions, sonar and altimeter see the
world as it is at each step; the paper's worlds are unchanged."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv3d.common.config import dump_toml
from auv3d.envs.config import EnvConfig, default_env_config
from auv3d.envs.core import COLLIDED, PARALLEL_MIN_ENVS, AUVBatch
from auv3d.sensors.sonar import ray_directions
from auv3d.world.obstacles import cast_rays, pad_obstacles
from auv3d.world.scenarios import ConfigError, load_scenario_file
from auv3d.world.terrain import height_at, save_terrain
from auv3d.world.terrain_scenarios import terrain_following


def _file(tmp_path, name, data) -> str:
    f = tmp_path / f"{name}.toml"
    f.write_text(dump_toml(data))
    return str(f)


def _batch(scenario, n=1, config=None):
    b = AUVBatch(n, scenario, config=config)
    for i in range(n):
        b.seed_env(i, i)
        b.reset_env(i)
    return b


def test_collision_and_sonar_see_a_moving_sphere_where_it_is_each_step(tmp_path):
    # A sphere 40 m ahead coming at 2 m/s; the vehicle held straight (v0, fins at zero)
    f = _file(tmp_path, "oncoming", {
        "waypoints": [[0, 0, 0], [100, 0, 0], [200, 0, 0]],
        "obstacles": [{"center": [40.0, 0.0, 0.0], "radius": 3.0, "velocity": [-2.0, 0, 0]}],
    })  # fmt: skip
    b = _batch(f)
    h = b.config.h
    rays = ray_directions(b.config.sonar)
    for k in range(1, 200):
        b.step(np.zeros((1, 2)))
        c = np.array([40.0 - 2.0 * k * h, 0.0, 0.0])
        p = b.sim.x[0, :3]
        assert b.clearance[0] == pytest.approx(np.linalg.norm(p - c) - 3.0, abs=1e-9)
        if k % b.config.sonar.update_period_steps == 0:  # a scan: of the sphere at c
            want = np.empty(rays.shape[:2])
            cast_rays(pad_obstacles([(c[None], np.array([3.0]))]), 0, p.copy(),
                      b.sim.x[0, 3:6].copy(), rays, b.config.sonar.range_m, want)  # fmt: skip
            np.testing.assert_allclose(b.dist[0], want, atol=1e-9)
        if b.flags[0, COLLIDED]:
            break
    # They meet where 1.5 m/s + 2 m/s closes 40 - 3 - 1 m: a collision, near x = 15 m
    assert b.flags[0, COLLIDED]
    assert 10.0 < b.sim.x[0, 0] < 20.0
    # A reset puts the sphere back at its start
    b.reset_env(0)
    assert b.obstacles.sphere_center[0, 0, 0] == 40.0


def test_a_still_world_has_no_moving_obstacles_and_v0_steps_as_before():
    b = _batch("advanced", 2)
    assert not b.obstacles.moving.any() and (b.obstacles.ter_id == -1).all()
    # the still obstacles stay where they are, bit for bit
    c0 = b.obstacles.sphere_center.copy()
    for _ in range(20):
        b.step(np.zeros((2, 2)))
    np.testing.assert_array_equal(b.obstacles.sphere_center, c0)


def test_seabed_collision_and_sonar_in_the_env(tmp_path):
    # A flat floor at 10 m; the vehicle dives (full elevator down) until it touches it.
    np.save(tmp_path / "floor.npy", np.full((50, 20), 10.0))
    f = _file(tmp_path, "floor", {
        "waypoints": [[0, 0, 0], [100, 0, 0], [200, 0, 0]],
        "terrain": {"file": "floor.npy", "spacing": [5.0, 5.0], "origin": [-20.0, -50.0]},
    })  # fmt: skip
    b = _batch(f)
    assert b.clearance[0] == pytest.approx(10.0)
    # the sonar's lowest rows see the floor: a level vehicle at depth 0, a ray at -70 deg
    assert b.dist[0, -1, 7] == pytest.approx(10.0 / math.sin(math.radians(70.0)), rel=1e-9)
    assert b.dist[0, 0, 7] == b.config.sonar.range_m  # looking up: open water
    for _ in range(600):
        b.step(np.array([[0.0, 1.0]]))
        if b.flags[0, COLLIDED]:
            break
    assert b.flags[0, COLLIDED]
    assert 8.5 < b.sim.x[0, 2] < 9.5  # within the 1 m safety radius of the floor


def test_seabed_removal_takes_the_floor_out_of_the_observed_image_and_keeps_what_rises(tmp_path):
    # A flat floor 10 m below the path, a sphere of r = 5 m standing on it 15 m ahead
    np.save(tmp_path / "floor.npy", np.full((50, 20), 10.0))
    f = _file(tmp_path, "floor_sphere", {
        "waypoints": [[0, 0, 0], [100, 0, 0], [200, 0, 0]],
        "terrain": {"file": "floor.npy", "spacing": [5.0, 5.0], "origin": [-20.0, -50.0]},
        "obstacles": [{"center": [15.0, 0.0, 5.0], "radius": 5.0}],
    })  # fmt: skip
    v1 = default_env_config("v1")
    b0 = _batch(f, config=v1)
    b1 = _batch(f, config=v1.replace(sensors={"sonar_floor_m": 1.0}))
    assert b1.altimeter.altitude[0] == pytest.approx(10.0)  # the filter turned the altimeter on
    R, d = b0.config.sonar.range_m, b0.dist[0]
    only = pad_obstacles([(np.array([[15.0, 0.0, 5.0]]), np.array([5.0]))])
    d_sphere = np.empty_like(d)
    cast_rays(only, 0, b0.sim.x[0, :3], b0.sim.x[0, 3:6], ray_directions(b0.config.sonar), R,
              d_sphere)  # fmt: skip
    sphere = (d_sphere < R) & (d_sphere <= d)
    floor = (d < R) & ~sphere
    assert floor.sum() > 20 and sphere.sum() > 3
    seen = b1.nav.dist_meas[0]  # the observed image, filtered
    assert (seen[floor] == R).all()  # every floor return is gone
    # of the sphere, what stands more than the 1 m margin above the floor along its ray stays
    kept = sphere & (seen < R)
    np.testing.assert_array_equal(seen[kept], d[kept])
    assert kept.sum() >= 0.7 * sphere.sum()
    assert 0 < b1.pooled[0].sum() < b0.pooled[0].sum()
    # the reward's truth is untouched
    assert b1.r_oa[0] == b0.r_oa[0]
    np.testing.assert_array_equal(b1.dist, b0.dist)
    with pytest.raises(ValueError, match="sensors.sonar_floor_m: v1 options"):
        EnvConfig().replace(sensors={"sonar_floor_m": 1.0})


def test_the_avoidance_reward_can_read_the_scan_after_seabed_removal(tmp_path):
    """`reward.oa_floor_removed`: r_oa is paid on the true scan with the floor taken out as
    the vehicle's processing takes it out; the sphere still costs, the observation is as
    without the option, and without seabed removal (or with no floor) nothing changes."""
    from auv3d.envs.reward import RewardConfig, obstacle_reward

    np.save(tmp_path / "floor.npy", np.full((50, 20), 10.0))  # as above: floor 10 m below
    f = _file(tmp_path, "floor_sphere", {
        "waypoints": [[0, 0, 0], [100, 0, 0], [200, 0, 0]],
        "terrain": {"file": "floor.npy", "spacing": [5.0, 5.0], "origin": [-20.0, -50.0]},
        "obstacles": [{"center": [15.0, 0.0, 5.0], "radius": 5.0}],
    })  # fmt: skip
    v1 = default_env_config("v1").replace(sensors={"sonar_floor_m": 1.0})
    plain = _batch(f, config=v1)
    oa = _batch(f, config=v1.replace(reward={"oa_floor_removed": True}))
    np.testing.assert_array_equal(oa.dist, plain.dist)  # the same scene, the same scan
    np.testing.assert_array_equal(oa.pooled, plain.pooled)  # and the same observed image
    seen = plain.nav.dist_meas[0]  # the filtered image (exact sensing: the truth filtered)
    assert (seen < plain.dist[0]).sum() == 0 and (seen > plain.dist[0]).sum() > 20
    c, R = oa.consts, oa.config.sonar.range_m
    want = obstacle_reward(seen, oa.sonar.beta, c.beta_sum, R, c.gamma_c, c.eps_c)
    assert oa.r_oa[0] == pytest.approx(want, rel=1e-12)
    assert plain.r_oa[0] < oa.r_oa[0] < 0.0  # the floor no longer costs, the sphere does
    # no seabed removal: the option does nothing
    off = default_env_config("v1")
    np.testing.assert_array_equal(_batch(f, config=off.replace(reward={"oa_floor_removed": True})
                                         ).r_oa, _batch(f, config=off).r_oa)  # fmt: skip
    with pytest.raises(ValueError, match="reward.oa_floor_removed: v1 options"):
        EnvConfig().replace(reward={"oa_floor_removed": True})
    with pytest.raises(ValueError, match="oa_floor_removed: expected true or false"):
        v1.replace(reward={"oa_floor_removed": 1})
    with pytest.raises(ValueError, match="oa_floor_removed must be true or false"):
        RewardConfig(oa_floor_removed=1)


def test_seabed_removal_leaves_a_sphere_the_altimeter_reads_below_the_vehicle(tmp_path):
    # Open water; a sphere 3 m under the vehicle's start, which the altimeter reads as a floor
    f = _file(tmp_path, "sphere_below", {
        "waypoints": [[0, 0, 0], [100, 0, 0], [200, 0, 0]],
        "obstacles": [{"center": [0.0, 0.0, 7.0], "radius": 4.0}],
    })  # fmt: skip
    for slope in (0.0, 30.0):  # flat, or a plane fitted up to 30 deg
        b = _batch(f, config=default_env_config("v1").replace(
            sensors={"sonar_floor_m": 2.0, "sonar_floor_slope_deg": slope}))  # fmt: skip
        assert b.altimeter.altitude[0] == pytest.approx(3.0)
        assert (b.dist[0] < b.config.sonar.range_m).sum() >= 5  # the sonar sees the sphere
        # most downward rays pass the sphere and read nothing: no floor, nothing removed
        np.testing.assert_array_equal(b.nav.dist_meas[0], b.dist[0])


def test_floor_filter_removes_a_flat_floor_within_its_margin_only():
    from auv3d.sensors.sonar_noise import floor_filter

    rays = ray_directions()
    R, alt = 25.0, 8.0
    att = np.array([0.05, -0.1, 0.7])  # rolled and pitched: d_z from the third row of R_zyx
    c = np.cos
    s = np.sin
    row = np.array([-s(att[1]), c(att[1]) * s(att[0]), c(att[1]) * c(att[0])])
    dz = rays @ row
    t_floor = np.where(dz > 0, alt / np.where(dz > 0, dz, 1.0), np.inf)
    img = np.where(t_floor < R, t_floor, R)
    hits = img < R
    img[hits] -= 0.4  # 0.4 m short of the flat floor: floor within a 0.5 m margin
    near = np.flatnonzero(hits.ravel())[::5]
    img.ravel()[near] = t_floor.ravel()[near] - 2.0  # 2 m above the floor: an object
    out = img.copy()
    floor_filter(out, att, rays, alt, R, 30.0, 0.5)
    keep = np.zeros(img.shape, dtype=bool)
    keep.ravel()[near] = True
    np.testing.assert_array_equal(out[keep], img[keep])
    assert (out[hits & ~keep] == R).all()
    tight = img.copy()
    floor_filter(tight, att, rays, alt, R, 30.0, 0.3)  # a margin below the 0.4 m: all stay
    np.testing.assert_array_equal(tight, img)
    none = img.copy()
    floor_filter(none, att, rays, 30.0, R, 30.0, 0.5)  # no floor reading: nothing removed
    np.testing.assert_array_equal(none, img)


def test_floor_filter_keeps_returns_that_reach_up_to_the_vehicles_depth():
    """`clear`: a return whose point lies less than `clear` below the vehicle stays, however
    well it fits the flat floor (a flank the altimeter's floor rises with); deeper ones go."""
    from auv3d.sensors.sonar_noise import floor_filter

    rays = ray_directions()
    R, alt, att = 25.0, 8.0, np.zeros(3)
    dz = rays[..., 2]  # level vehicle: the NED down component is the body one
    t_floor = np.where(dz > 0, alt / np.where(dz > 0, dz, 1.0), np.inf)
    img = np.where(t_floor < R, t_floor - 0.2, R)  # a flat floor, within a 1 m margin
    hits = img < R
    depth = img * dz  # how far below the vehicle each return's point lies
    assert depth[hits].min() < 7.9  # (t_f - 0.2) d_z = 8 - 0.2 d_z
    for clear in (0.0, 7.9, 7.95, 9.0):
        out = img.copy()
        floor_filter(out, att, rays, alt, R, 30.0, 1.0, clear)
        shallow = hits & (depth < clear)
        np.testing.assert_array_equal(out[shallow], img[shallow])
        assert (out[hits & ~shallow] == R).all()
    assert (hits & (depth < 7.95) & (depth >= 7.9)).any()  # the two clearances differ


def _plane_scan(rays, att, alt, slope, R):
    """Ranges to the floor plane z = alt - slope x (rising ahead, yaw-free axes) from a
    vehicle at roll, pitch `att`; R where a ray does not meet it within range."""
    sp, cp, st, ct = np.sin(att[0]), np.cos(att[0]), np.sin(att[1]), np.cos(att[1])
    bx, by, bz = rays[..., 0], rays[..., 1], rays[..., 2]
    ux = ct * bx + st * sp * by + st * cp * bz
    uz = -st * bx + ct * sp * by + ct * cp * bz
    den = uz + slope * ux
    t = np.where(den > 0, alt / np.where(den > 0, den, 1.0), np.inf)
    return np.where(t < R, t, R), uz


def test_a_floor_rising_ahead_stays_whole_as_flat_and_goes_with_the_fitted_plane():
    """`max_slope`: the flat floor's check fails on a 15 deg rise (every return nearer than
    the flat floor puts it), so nothing is removed; the fitted plane (up to 30 deg) takes the
    whole floor out, and keeps what stands proud of it and what reaches up within `clear`
    (a sphere under the vehicle: the next test)."""
    from auv3d.sensors.sonar_noise import floor_filter

    rays = ray_directions()
    R, alt, att = 25.0, 8.0, np.array([0.03, -0.05, 1.1])  # heading does not matter
    img, uz = _plane_scan(rays, att, alt, math.tan(math.radians(15.0)), R)
    hits = img < R
    assert hits.sum() > 40
    flat = img.copy()
    floor_filter(flat, att, rays, alt, R, 30.0, 16.0, 0.0, 0.0)
    np.testing.assert_array_equal(flat, img)  # the flat floor's check failed, even at 16 m
    tilted = img.copy()
    floor_filter(tilted, att, rays, alt, R, 30.0, 2.0, 0.0, math.tan(math.radians(30.0)))
    assert (tilted == R).all()  # the whole floor went
    # something 3 m proud of the floor (nearer along its rays) stays, and so do returns
    # whose point lies less than 4 m below the vehicle
    proud = img.copy()
    obj = np.flatnonzero(hits.ravel())[::7]
    proud.ravel()[obj] -= 3.0 / np.maximum(uz.ravel()[obj], 0.2)
    out = proud.copy()
    floor_filter(out, att, rays, alt, R, 30.0, 2.0, 4.0, math.tan(math.radians(30.0)))
    keep = np.zeros(img.shape, dtype=bool)
    keep.ravel()[obj] = True
    keep |= hits & (proud * uz < 4.0)
    np.testing.assert_array_equal(out[keep], proud[keep])
    assert (out[hits & ~keep] == R).all()
    # a flat floor: the fitted plane is level and removes what the flat one does
    level, _ = _plane_scan(rays, att, alt, 0.0, R)
    a, b = level.copy(), level.copy()
    floor_filter(a, att, rays, alt, R, 30.0, 2.0, 0.0, 0.0)
    floor_filter(b, att, rays, alt, R, 30.0, 2.0, 0.0, math.tan(math.radians(30.0)))
    assert (a == R).all() and (b == R).all()


def test_scenario_files_name_terrain_files_and_bad_ones_are_one_line_errors(tmp_path):
    sc = terrain_following()
    save_terrain(sc.terrain, tmp_path / "floor.csv")
    data = {"waypoints": sc.path.waypoints.tolist(), "altitude": 6.0,
            "terrain": {"file": "floor.csv", "spacing": sc.terrain.spacing.tolist(),
                        "origin": sc.terrain.origin.tolist()}}  # fmt: skip
    back = load_scenario_file(_file(tmp_path, "tf", data))
    np.testing.assert_array_equal(back.terrain.heights, sc.terrain.heights)
    assert back.altitude == 6.0
    gen = load_scenario_file(_file(tmp_path, "gen", {**data, "terrain": {"seed": 3}}))
    assert gen.terrain.shape == (81, 41)
    np.save(tmp_path / "bad.npy", np.array([[1.0, np.nan], [1.0, 1.0]]))
    for terrain, message in (
        ({"file": "bad.npy", "spacing": [1, 1]}, r"bad.npy: height at node \(0, 1\)"),
        ({"file": "none.npy", "spacing": [1, 1]}, "terrain file not found"),
        ({"file": "floor.csv"}, "needs its grid spacing"),
        ({"offset": 1.0}, "give either file"),
        ({"seed": 1, "file": "floor.csv"}, "give either file"),
    ):
        with pytest.raises((ConfigError, FileNotFoundError), match=message):
            load_scenario_file(_file(tmp_path, "bad", {**data, "terrain": terrain}))


def _alt_config(noise):
    return default_env_config("v1").replace(observation={"altitude": True},
                                            sensors={"noise": noise})  # fmt: skip


def test_altimeter_is_exact_at_noise_0_and_noisy_at_noise_1():
    exact = _batch("terrain_following", 1, _alt_config(0.0))
    noisy = _batch("terrain_following", 1, _alt_config(1.0))
    again = _batch("terrain_following", 1, _alt_config(1.0))
    assert exact.obs_names[-1] == "altitude"
    ter = exact.scenarios[0].terrain
    errs = []
    for _ in range(100):
        exact.step(np.zeros((1, 2)))
        noisy.step(np.zeros((1, 2)))
        again.step(np.zeros((1, 2)))
        x = exact.sim.x[0]
        # Level-ish flight over gentle terrain: the beam's altitude is close to the height
        # above the point straight below; on a flat patch it is exact.
        below = float(height_at(ter, x[0], x[1])) - x[2]
        assert exact.altimeter.altitude[0] == pytest.approx(below, abs=0.3)
        assert exact.obs[0, -1] == pytest.approx(min(exact.altimeter.altitude[0] / 20.0, 1.0),
                                                 abs=1e-6)  # fmt: skip
        errs.append(noisy.altimeter.altitude[0] - exact.altimeter.altitude[0])
        assert noisy.altimeter.altitude[0] == again.altimeter.altitude[0]  # seeded
    errs = np.array(errs)
    assert 0.005 < errs.std() < 0.1  # ~1 cm + 0.25 % of ~7 m at noise 1
    assert np.any(errs != 0.0)


def test_altimeter_reads_an_exact_flat_floor(tmp_path):
    np.save(tmp_path / "floor.npy", np.full((50, 20), 12.0))
    f = _file(tmp_path, "floor", {
        "waypoints": [[0, 0, 2], [100, 0, 2], [200, 0, 2]],
        "terrain": {"file": "floor.npy", "spacing": [5.0, 5.0], "origin": [-20.0, -50.0]},
    })  # fmt: skip
    b = _batch(f, 1, _alt_config(0.0))
    assert b.altimeter.altitude[0] == pytest.approx(10.0, abs=1e-12)
    assert b.obs[0, -1] == pytest.approx(0.5, abs=1e-6)


def test_terrain_level_starts_clear_and_keeps_its_path_above_the_floor():
    b = _batch("terrain", 8)
    for i in range(8):
        sc = b.scenarios[i]
        assert b.clearance[i] > 2.0
        p = sc.path
        u = np.linspace(0, p.length, 400)
        pts = np.array([p.position(v) for v in u])
        alt = height_at(sc.terrain, pts[:, 0], pts[:, 1]) - pts[:, 2]
        assert np.isfinite(alt).all()  # the map covers the path
        assert alt.min() >= 0.75 * sc.altitude - 0.3
    assert len({b.scenarios[i].altitude for i in range(8)}) == 8  # a new world per episode


def test_terrainmix_mixes_seabed_and_obstacle_episodes_in_one_batch():
    from auv3d.world.terrain_scenarios import MIX_LEVELS

    b = _batch("terrainmix", 24)
    kinds = [b.scenarios[i].name.split("/")[1] for i in range(24)]
    assert "terrain" in kinds and set(kinds) - {"terrain"} <= set(MIX_LEVELS)
    assert 6 <= kinds.count("terrain") <= 18  # about half (24 draws of p = 0.5)
    for i, kind in enumerate(kinds):
        sc = b.scenarios[i]
        assert (sc.terrain is not None) == (kind == "terrain")
        assert (b.obstacles.ter_id[i] >= 0) == (kind == "terrain")
        if kind != "terrain":  # an open-water level's spheres, none of a seabed episode
            assert len(sc.obstacle_radii) >= 1
    # an env slot that held a seabed episode flies open water after the next draw, and back
    for _ in range(6):
        for i in range(24):
            b.reset_env(i)
            assert (b.obstacles.ter_id[i] >= 0) == (b.scenarios[i].terrain is not None)


def _each_slot_through_redraws(b, check):
    """`check(i, kind)` for every slot of batch `b` (kind: its episode's level within the
    mix), then 5 steps and a new draw for every slot; three times over, every observation
    finite at the end."""
    n = len(b.scenarios)
    for _ in range(3):
        for i in range(n):
            check(i, b.scenarios[i].name.split("/")[1])
        for _ in range(5):
            b.step(np.zeros((n, 2)))
        for i in range(n):
            b.reset_env(i)
    assert np.isfinite(b.obs).all()


def test_oceanmix_holds_seabed_noisy_current_and_traffic_episodes_in_one_batch():
    from auv3d.world.terrain_scenarios import OCEAN_LEVELS

    n = 60
    b = _batch("oceanmix", n)
    assert b.source.has_noisy_current and b.xi.shape[1] > 1
    kinds = [b.scenarios[i].name.split("/")[1] for i in range(n)]
    assert {"terrain", "expert", "traffic"} <= set(kinds) <= {"terrain", *OCEAN_LEVELS}
    assert 12 <= kinds.count("terrain") <= 36  # about 40 % (60 draws of p = 0.4)

    def check(i, kind):  # each slot carries its own episode's world: seabed, current, movers
        assert (b.obstacles.ter_id[i] >= 0) == (kind == "terrain")
        assert b._noisy_current[i] == (kind == "expert")
        assert b.obstacles.moving[i] == (kind == "traffic")
        assert (b.scenarios[i].current_params is not None) == (kind == "expert")

    _each_slot_through_redraws(b, check)


def test_seabedmix_holds_every_kind_of_episode_and_grows_its_map_bank_for_a_canyon():
    n = 60
    b = _batch("seabedmix", n)
    seabed = {"terrain", "canyons_seamounts"}
    kinds = [b.scenarios[i].name.split("/")[1] for i in range(n)]
    assert {"terrain", "canyons_seamounts", "traffic_encounters"} <= set(kinds)
    assert 4 <= kinds.count("canyons_seamounts") <= 24  # about 20 % (60 draws of p = 0.2)

    def check(i, kind):
        sc = b.scenarios[i]
        assert (b.obstacles.ter_id[i] >= 0) == (kind in seabed) == (sc.terrain is not None)
        if sc.terrain is not None:  # the map the env flies over is this episode's
            nx, ny = sc.terrain.heights.shape
            slot = b.obstacles.ter_id[i]
            assert tuple(b.obstacles.ter_size[slot]) == (nx, ny)
            np.testing.assert_array_equal(b.obstacles.ter_h[slot, :nx, :ny], sc.terrain.heights)
        assert b.obstacles.moving[i] == kind.startswith("traffic")

    _each_slot_through_redraws(b, check)


def test_a_level_mix_draws_its_parts_by_weight_and_rejects_what_is_not_a_level():
    from auv3d.world.scenarios import ScenarioSource

    spec = "mix:terrain=0.2,traffic_encounters=0.5,expert=0.2,expert=0.1"
    src = ScenarioSource(spec)
    assert src.parts == ("terrain", "traffic_encounters", "expert")
    assert src.has_terrain and src.has_noisy_current and src.max_cylinders == 1
    rng = np.random.default_rng(3)
    kinds = [src.sample(rng).name.split("/")[1] for _ in range(3000)]
    for name, share in (("terrain", 0.2), ("traffic_encounters", 0.5), ("expert", 0.3)):
        assert abs(kinds.count(name) / 3000 - share) < 0.03  # 3 sigma of 3000 draws
    b = _batch(spec, 24)  # a batch flies it: seabed, movers and current, slot by slot
    for i in range(24):
        sc = b.scenarios[i]
        assert (b.obstacles.ter_id[i] >= 0) == (sc.terrain is not None)
        assert b.obstacles.moving[i] == ("traffic_encounters" in sc.name)
    b.step(np.zeros((24, 2)))
    assert np.isfinite(b.obs).all()
    bad_specs = (("mix:terrain", "level=weight"), ("mix:terrain=-1", "weight > 0"),
                 ("mix:horizontal=1", "fixed scenario"), ("mix:nope=1", "unknown"))  # fmt: skip
    for bad, msg in bad_specs:
        with pytest.raises(ValueError, match=msg):
            ScenarioSource(bad)


def test_canyons_seamounts_level_draws_both_and_puts_the_path_where_it_says():
    b = _batch("canyons_seamounts", 16)
    kinds = [b.scenarios[i].name.split("/")[1] for i in range(16)]
    assert set(kinds) == {"canyon", "seamount"}
    for i, kind in enumerate(kinds):
        sc = b.scenarios[i]
        pts = np.array([sc.path.position(u) for u in np.linspace(0, sc.path.length, 200)])
        floor = height_at(sc.terrain, pts[:, 0], pts[:, 1])
        assert np.isfinite(floor).all()  # the map covers the path
        if kind == "canyon":  # the path runs along the canyon's flat floor at its altitude
            assert 5.0 <= sc.altitude <= 9.0
            assert np.median(floor - pts[:, 2]) == pytest.approx(sc.altitude, abs=0.05)
        else:  # a straight level path that the summit rises 5-15 m above (the nodes of the
            # 4 m grid miss the summit by at most 0.7 m for these heights and widths)
            assert np.ptp(pts[:, 2]) < 1e-9
            assert 4.3 <= pts[0, 2] - sc.terrain.heights.min() <= 15.0
    for _ in range(20):
        b.step(np.zeros((16, 2)))
    assert np.isfinite(b.obs).all()
    # an evaluation summarises the altitude error over the episodes that command one
    from auv3d.analysis.evaluate import AutopilotPolicy, evaluate

    m, ros = evaluate(AutopilotPolicy(), "canyons_seamounts", episodes=6, seed=0)
    assert 0 < sum("altitude" in r.meta for r in ros) < 6 and m["episodes"] == 6
    assert 0 <= m["mean_altitude_error_m"] <= m["max_altitude_error_m"] < 50


def test_traffic_level_moves_and_is_seeded():
    a, b = _batch("traffic", 4), _batch("traffic", 4)
    assert a.obstacles.moving.all()
    np.testing.assert_array_equal(a.obstacles.sphere_velocity, b.obstacles.sphere_velocity)
    for i in range(4):
        sc = a.scenarios[i]
        moving = np.any(sc.obstacle_velocities != 0, axis=1)
        d = np.linalg.norm(sc.obstacle_centers[moving] - sc.x0[:3], axis=1)
        assert (d - sc.obstacle_radii[moving] >= 20.0).all()


@pytest.mark.parametrize("scenario", ["terrain", "traffic"])
def test_parallel_and_serial_kernels_agree_over_seabed_and_traffic(scenario, monkeypatch):
    import auv3d.envs.core as core

    cfg = EnvConfig()
    acts = np.random.default_rng(3).uniform(-1, 1, (30, 2, 2))
    out = {}
    for name, kernel in (("serial", core._step_serial), ("parallel", core._step_parallel)):
        monkeypatch.setattr(core, "_step_serial", kernel)
        b = _batch(scenario, 2, cfg)
        rows = []
        for t in range(30):
            b.step(acts[t])
            rows.append((b.obs.copy(), b.clearance.copy(), b.obstacles.sphere_center.copy()))
        out[name] = rows
    for s, p in zip(out["serial"], out["parallel"], strict=True):
        for x, y in zip(s, p, strict=True):
            np.testing.assert_array_equal(x, y)
    assert PARALLEL_MIN_ENVS > 2


def test_moving_obstacles_survive_a_scenario_file_round_trip(tmp_path):
    from auv3d.world.scenarios import scenario_to_dict
    from auv3d.world.traffic import crossing_traffic

    sc = crossing_traffic()
    back = load_scenario_file(_file(tmp_path, "ct", scenario_to_dict(sc)))
    np.testing.assert_array_equal(back.obstacle_velocities, sc.obstacle_velocities)
    np.testing.assert_array_equal(back.cylinder_velocities, sc.cylinder_velocities)
    np.testing.assert_array_equal(back.cylinders.center, sc.cylinders.center)


def test_evaluation_reports_the_altitude_error_of_terrain_following():
    from auv3d.analysis.evaluate import AutopilotPolicy, evaluate, markdown_table

    m, rollouts = evaluate(AutopilotPolicy(), "terrain_following", 2, 1000, record=1,
                           progress=False)  # fmt: skip
    assert m["success_rate"] == 1.0 and m["collision_rate"] == 0.0
    # the path sits at 6 m above the shallowest floor near each waypoint and the autopilot
    # tracks it to centimetres: the altitude straight below is 6 m or more, by up to a few
    # metres over the dips (2.4 m on average, 6.0 at most, measured)
    assert 1.5 < m["mean_altitude_error_m"] < 3.5
    assert m["min_altitude_m"] > 5.5
    assert m["max_altitude_error_m"] >= m["mean_altitude_error_m"]
    ro = rollouts[0]
    s = ro.summary()
    assert s["mean_altitude_error_m"] == pytest.approx(m["mean_altitude_error_m"], rel=0.05)
    assert "altitude error mean / max [m]" in markdown_table({"terrain_following": m})


def test_traffic_encounters_level_draws_the_fixed_tests_encounters_with_their_numbers():
    from auv3d.world.traffic import CRUISE, HEAD_ON_MEETING

    b = _batch("traffic_encounters", 24)
    kinds = [b.scenarios[i].name.split("/")[1] for i in range(24)]
    assert set(kinds) == {"crossing", "head_on", "turning"}
    assert b.obstacles.moving.all()
    for i, kind in enumerate(kinds):
        sc = b.scenarios[i]
        assert sc.path.length == pytest.approx(100.0)
        c, v = sc.obstacle_centers, sc.obstacle_velocities
        gap = np.linalg.norm(c - sc.x0[:3], axis=1) - sc.obstacle_radii
        assert (gap >= 20.0).all()  # every mover starts clear of the vehicle
        if kind == "crossing":  # each crosser meets the path when the vehicle would, +-15 %
            late = -c[:, 1] / v[:, 1] * CRUISE / c[:, 0]
            assert ((0.85 <= late) & (late <= 1.15)).all()
            assert sc.cylinders.count == 1 and np.ptp(late) < 1e-9  # one timing for both
        elif kind == "head_on":  # down the path, the school beside it
            assert (v[:, 0] < 0).all() and (v[:, 1:] == 0).all() and c[0, 1] == 0.0
            meet = c[0, 0] * CRUISE / (CRUISE - v[0, 0])  # where a vehicle at cruise meets it
            assert HEAD_ON_MEETING[0] <= meet <= HEAD_ON_MEETING[1]
        else:  # a tracked turner reaching the path after running its two legs
            assert sc.tracks.count == 1
            turn, out = sc.tracks.points
            legs = abs(c[0, 0] - turn[0]) + abs(turn[1])
            late = legs / np.linalg.norm(v[0]) * CRUISE / turn[0]
            assert 0.85 <= late <= 1.15 and np.sign(out[1]) == -np.sign(turn[1])
    # real encounters: the autopilot, which ignores obstacles, meets most of them
    from auv3d.analysis.evaluate import AutopilotPolicy, evaluate

    m, _ = evaluate(AutopilotPolicy(), "traffic_encounters", episodes=30, seed=0, record=False)
    assert m["collision_rate"] >= 0.6


def test_the_turners_level_is_the_encounters_turner_alone():
    """``traffic_turners`` draws only the turner, by the encounters' own function, and
    `traffic_encounters` keeps all three kinds; bad kinds are refused in one line."""
    from auv3d.world.traffic import LEVELS, TrafficEncounters

    b = _batch("traffic_turners", 12)
    assert {b.scenarios[i].name for i in range(12)} == {"traffic_encounters/turning"}
    assert all(b.scenarios[i].tracks.count == 1 for i in range(12))
    assert LEVELS["traffic_encounters"].kinds == (0, 1, 2)
    for bad in ((), (3,), (2, 2)):
        with pytest.raises(ValueError, match="kinds must be distinct values of 0, 1, 2") as e:
            TrafficEncounters(kinds=bad)
        assert "\n" not in str(e.value)
