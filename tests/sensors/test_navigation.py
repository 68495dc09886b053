"""Sensor models and navigation in the batched env: the noise has its configured statistics,
noise 0 is the exact env bit for bit, the same seed gives the same noise, the estimator
converges, and the truth (state, reward, episode rules) never sees the noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv3d.envs.config import ConfigError, EnvConfig, from_dict
from auv3d.envs.core import AUVBatch
from auv3d.envs.observation import observation_layout
from auv3d.sensors.navigation import SensorConfig
from auv3d.sensors.sonar import pool_closeness_kernel
from auv3d.sim import guidance as gd
from auv3d.vehicle.rotations import Rzyx

DEG = math.pi / 180
H = 0.1
# Every number of a model (the others of SensorConfig are timing and filter tuning)
MODEL_FIELDS = [f for f, v in SensorConfig().__dict__.items()
                if f not in ("noise", "fix_period_s", "current_process_sigma",
                             "current_prior_sigma", "sonar_latency", "fix_bearing_split",
                             "usbl_position")]  # fmt: skip


def only(noise: float = 1.0, **numbers) -> EnvConfig:
    """Noise `noise` with only the given model numbers non-zero."""
    sensors = {f: 0.0 for f in MODEL_FIELDS} | numbers | {"noise": noise}
    return EnvConfig().replace(sensors=sensors)


def batch(n: int, scenario: str = "beginner", config: EnvConfig | None = None, seed: int = 0):
    b = AUVBatch(n, scenario, config=config)
    for i in range(n):
        b.seed_env(i, seed + i)
        b.reset_env(i)
    return b


def run(b: AUVBatch, steps: int, actions=None, **getters):
    """Step with zero (or the given) actions; stack what each getter returns after each step."""
    out = {k: [] for k in getters}
    a = np.zeros((b.num_envs, 2)) if actions is None else actions
    for t in range(steps):
        b.step(a if a.ndim == 2 else a[t])
        for k, g in getters.items():
            out[k].append(np.array(g(b), copy=True))
    return {k: np.stack(v) for k, v in out.items()}


def wrap(a):
    return np.angle(np.exp(1j * a))


# --- statistics of each model -----------------------------------------------------------------


def test_ahrs_white_noise_has_the_configured_sigma():
    b = batch(64, config=only(attitude_sigma_deg=0.2, heading_sigma_deg=0.5,
                              rate_sigma_deg_s=0.05))  # fmt: skip
    r = run(b, 200, meas=lambda b: b.arrays.meas, x=lambda b: b.sim.x)
    att = wrap(r["meas"][..., 3:6] - r["x"][..., 3:6]).reshape(-1, 3).std(axis=0)
    rates = (r["meas"][..., 9:12] - r["x"][..., 9:12]).reshape(-1, 3).std(axis=0)
    np.testing.assert_allclose(att / DEG, [0.2, 0.2, 0.5], rtol=0.03)
    np.testing.assert_allclose(rates / DEG, [0.05, 0.05, 0.05], rtol=0.03)


def test_ahrs_bias_random_walk_and_turn_on_bias():
    walk = dict(
        attitude_bias_walk_deg=0.005, heading_bias_walk_deg=0.02, rate_bias_walk_deg_s=0.002
    )
    b = batch(64, config=only(**walk))
    r = run(b, 200, bias=lambda b: b.nav.bias)
    steps = np.diff(r["bias"], axis=0).reshape(-1, 6).std(axis=0)
    expect = np.array([0.005, 0.005, 0.02, 0.002, 0.002, 0.002]) * DEG * math.sqrt(H)
    np.testing.assert_allclose(steps, expect, rtol=0.03)
    # noise 2: twice the numbers
    b2 = batch(64, config=only(2.0, **walk))
    r2 = run(b2, 200, bias=lambda b: b.nav.bias)
    np.testing.assert_allclose(np.diff(r2["bias"], axis=0).reshape(-1, 6).std(axis=0),
                               2 * expect, rtol=0.03)  # fmt: skip
    b = batch(600, config=only(heading_bias_deg=1.0, rate_bias_deg_s=0.05))
    np.testing.assert_allclose(b.nav.bias[:, 2].std() / DEG, 1.0, rtol=0.12)
    np.testing.assert_allclose(b.nav.bias[:, 3:].std() / DEG, 0.05, rtol=0.08)
    assert np.all(b.nav.bias[:, :2] == 0.0)


def test_dvl_noise_grows_with_speed_and_pings_drop_out_at_the_rate():
    p = 0.05
    cfg = only(dvl_sigma_frac=0.002, dvl_sigma_m_s=0.001, dvl_water_sigma_frac=0.005,
               dvl_water_sigma_m_s=0.005, dvl_dropout=p)  # fmt: skip
    b = batch(64, config=cfg)
    r = run(b, 200, meas=lambda b: b.arrays.meas, x=lambda b: b.sim.x, v_n=lambda b: b.sim.v_n,
            dvl=lambda b: b.nav.dvl, ok=lambda b: b.nav.dvl_ok)  # fmt: skip
    ok = r["ok"]
    n = ok.size
    assert abs((~ok).mean() - p) < 4 * math.sqrt(p * (1 - p) / n)
    # water track: the observation's nu_r
    vr = r["x"][..., 6:9]
    sig = 0.005 * np.linalg.norm(vr, axis=-1, keepdims=True) + 0.005
    z = ((r["meas"][..., 6:9] - vr) / sig)[ok]
    np.testing.assert_allclose(z.std(axis=0), 1.0, rtol=0.03)
    # bottom track: v_g^b = R^T v_n
    R = np.array([[Rzyx(*x[3:6]) for x in xs] for xs in r["x"]])
    vg = np.einsum("tnji,tnj->tni", R, r["v_n"])
    sig = 0.002 * np.linalg.norm(vg, axis=-1, keepdims=True) + 0.001
    z = ((r["dvl"][..., :3] - vg) / sig)[ok]
    np.testing.assert_allclose(z.std(axis=0), 1.0, rtol=0.03)
    # a lost ping holds the last reading
    t, i = np.nonzero(~ok[1:])
    assert t.size > 0
    np.testing.assert_array_equal(r["meas"][t + 1, i, 6:9], r["meas"][t, i, 6:9])


def test_depth_noise_and_the_noise_scale():
    for noise in (0.5, 1.0, 2.0):  # 25,600 readings: the sigma's own spread is 0.44 %
        b = batch(64, config=only(noise, depth_sigma_m=0.05))
        r = run(b, 400, meas=lambda b: b.arrays.meas, x=lambda b: b.sim.x)
        std = (r["meas"][..., 2] - r["x"][..., 2]).std()
        assert abs(std / (0.05 * noise) - 1) < 0.03, (noise, std)


def test_noise_free_models_dead_reckon_the_truth():
    # Navigation on with every sensor perfect: dead reckoning, current and guidance follow the
    # truth (up to the trapezoid rule against RK4), from the first step on.
    b = batch(8, "expert", only())
    r = run(b, 300, p=lambda b: b.nav.p_est, x=lambda b: b.sim.x, c=lambda b: b.nav.c_est,
            vc=lambda b: b.sim.v_c_n, tr=lambda b: b.nav.track,
            true_tr=lambda b: b.sim.track)  # fmt: skip
    assert np.abs(r["p"] - r["x"][..., :3]).max() < 0.02
    assert np.abs(r["c"] - r["vc"]).max() < 1e-9
    assert (
        np.abs(wrap(r["tr"][..., gd.CHI_ERR] - r["true_tr"][..., gd.CHI_ERR])).max() < 1e-2
    )  # 2 cm at 3 m


def test_position_fixes_bound_the_dead_reckoning_drift():
    def err_at_60s(fix_period):
        cfg = only(heading_bias_deg=5.0, fix_sigma_m=0.5).replace(
            sensors={"fix_period_s": fix_period}
        )
        b = batch(32, config=cfg)
        r = run(b, 600, p=lambda b: b.nav.p_est, x=lambda b: b.sim.x)
        return np.hypot(*(r["p"][-1, :, :2] - r["x"][-1, :, :2]).T).mean()

    drift, fixed = err_at_60s(1e6), err_at_60s(30.0)
    assert drift > 4.0  # 60 s at 1.5 m/s with a 5 deg heading bias: ~7 m
    assert fixed < 0.6 * drift


def test_heading_bias_is_estimated_from_the_fixes():
    """The filter's error state includes the AHRS heading bias: a 3 deg bias (three times the
    realistic turn-on spread), seen only through the position fixes, is estimated to a small
    fraction of itself within a few fixes, and the bias-corrected dead reckoning keeps the
    position error near the fixes' own noise."""
    cfg = only(heading_bias_deg=3.0, fix_sigma_m=1.0, heading_sigma_deg=0.5,
               dvl_sigma_frac=0.002, dvl_sigma_m_s=0.001)  # fmt: skip
    b = batch(100, "beginner", cfg)
    r = run(b, 1500, bias=lambda b: b.nav.bias[:, 2], est=lambda b: b.nav.psi_bias,
            p=lambda b: b.nav.p_est[:, :2], x=lambda b: b.sim.x[:, :2])  # fmt: skip
    err0 = np.sqrt(np.mean(r["bias"][0] ** 2))
    err = np.sqrt(np.mean((r["bias"][-1] - r["est"][-1]) ** 2))
    assert err0 > 2.0 * DEG and err < 0.25 * err0
    pos = np.hypot(*(r["p"][-1] - r["x"][-1]).T)
    assert np.median(pos) < 1.0


def test_position_filter_is_consistent():
    """Its covariance is the error it makes: the normalised squared position error
    e^T P^-1 e just before the fixes averages 2 (chi-square, 2 degrees of freedom) over many
    vehicles and fixes, at the realistic numbers."""
    cfg = EnvConfig().replace(sensors={"noise": 1.0})
    b = batch(200, "beginner", cfg)
    fix = b.nav_consts.fix_steps
    nees = []
    for t in range(1, 6 * fix + 1):
        b.step(np.zeros((b.num_envs, 2)))
        if t % fix == fix - 1:  # the prediction before the next fix
            e = b.sim.x[:, :2] - b.nav.p_est[:, :2]
            P = b.nav.P_nav[:, :2, :2]
            nees.append(np.einsum("ni,nij,nj->n", e, np.linalg.inv(P), e))
    m = float(np.mean(nees))
    assert 1.4 < m < 2.8, m


def test_current_estimate_converges_from_the_zero_prior():
    b = batch(32, "expert", EnvConfig().replace(sensors={"noise": 1.0}))
    err0 = np.linalg.norm(b.nav.c_est - b.sim.v_c_n, axis=1)
    assert np.all(b.nav.c_est == 0.0) and err0.min() >= 0.5  # expert: 0.5 <= V_c <= 1 m/s
    r = run(b, 200, c=lambda b: b.nav.c_est, vc=lambda b: b.sim.v_c_n)
    late = np.linalg.norm(r["c"][100:] - r["vc"][100:], axis=-1)  # after 10 s
    assert late.mean() < err0.mean() / 10, (late.mean(), err0.mean())
    # and the observation's current is that estimate
    assert np.allclose(b.arrays.meas[:, 12:15], b.nav.c_est)


# --- the USBL model ---------------------------------------------------------------------------


def _reset_fix_errors(n: int, **numbers) -> tuple[np.ndarray, AUVBatch]:
    """(n, 2) horizontal errors of the reset's fix (the estimate starts at it) with only the
    fix model on, and the batch."""
    b = batch(n, "beginner", only(**numbers))
    return b.nav.p_est[:, :2] - b.sim.x[:, :2], b


def test_usbl_fix_sigma_grows_with_the_slant_range():
    """sigma = max(sigma_min, k_range rho) per horizontal axis, at the configured numbers; the
    filter starts with that sigma as its variance (each fix's own sigma)."""
    k = 0.01
    for lift, want in ((0.0, 0.3), (150.0, 1.5), (400.0, 4.0)):
        # beginner paths start at the origin (the vehicle within ~10 m of it): the
        # transducer `lift` m above the origin
        e, b = _reset_fix_errors(2000, fix_sigma_m=0.3, fix_range_frac=k,
                                 usbl_position=(0.0, 0.0, -lift))  # fmt: skip
        rho = np.linalg.norm(b.sim.x[:, :3] - b.nav.usbl, axis=1)
        sigma = np.maximum(0.3, k * rho)
        assert abs(np.median(sigma) - want) < 0.1
        np.testing.assert_allclose((e / sigma[:, None]).std(axis=0), 1.0, rtol=0.08)
        np.testing.assert_allclose(np.sqrt(b.nav.P_nav[:, 0, 0]), sigma, rtol=0.02)


def test_usbl_bearing_split_puts_the_large_error_across_the_bearing():
    e, b = _reset_fix_errors(2000, fix_sigma_m=0.2, fix_range_frac=0.01, fix_bearing_split=True,
                             usbl_position=(-300.0, 0.0, 0.0))  # fmt: skip
    # the transducer lies ~300 m south: north is the bearing, east across it
    np.testing.assert_allclose(e.std(axis=0), [0.2, 3.0], rtol=0.08)
    np.testing.assert_allclose(np.sqrt(b.nav.P_nav[:, [0, 1], [0, 1]]).mean(axis=0), [0.2, 3.0],
                               rtol=0.05)  # fmt: skip
    across = e[:, 1] / np.abs(e[:, 1]).mean()
    assert abs(np.corrcoef(e[:, 0], across)[0, 1]) < 0.1  # independent along and across


def test_default_transducer_is_at_the_surface_above_the_start():
    b = batch(3, "expert", EnvConfig().replace(sensors={"noise": 1.0}))
    for i in range(3):
        start = b.scenarios[i].path.waypoints[0]
        np.testing.assert_array_equal(b.nav.usbl[i], [start[0], start[1], 0.0])


def test_no_fix_comes_faster_than_the_two_way_travel_time():
    """Asked for every step (0.1 s), fixes from a transducer 1.5 km away come every 2 s (two
    ways at 1500 m/s), and the filter counts exactly those."""
    b = batch(4, "beginner", only(fix_sigma_m=0.3, fix_period_s=0.1,
                                  usbl_position=(0.0, 0.0, -1500.0)))  # fmt: skip
    assert b.nav_consts.fix_steps == 1
    r = run(b, 400, c=lambda b: b.nav.fix_count)
    gaps = np.diff(np.flatnonzero(np.diff(r["c"][:, 0]) > 0))
    assert gaps.min() >= 20 and gaps.max() <= 21  # 2 rho / c = 2.0 s (rho grows a little)
    near = batch(4, "beginner", only(fix_sigma_m=0.3, fix_period_s=0.1))
    r = run(near, 50, c=lambda b: b.nav.fix_count)
    assert (r["c"][-1] == 51).all()  # a few metres away: a fix every step, and the reset's


def test_fixes_are_lost_at_the_drop_rate():
    p = 0.3
    b = batch(200, "beginner", only(fix_sigma_m=0.3, fix_period_s=0.1, fix_dropout=p))
    steps = 100
    run(b, steps)
    got = (b.nav.fix_count - 1).sum() / (200 * steps)  # the reset's fix is never lost
    sd = math.sqrt(p * (1 - p) / (200 * steps))
    assert abs(got - (1 - p)) < 4 * sd, got


def test_noise_two_doubles_every_sigma_and_the_fix_period():
    one, two = (SensorConfig(noise=k).consts(H) for k in (1.0, 2.0))
    assert one.fix_steps == round(5.0 / H) and two.fix_steps == 2 * one.fix_steps
    assert two.fix_min == 2 * one.fix_min == 0.6 and two.fix_frac == 2 * one.fix_frac == 0.02
    assert two.p_fix_drop == 2 * one.p_fix_drop
    half = SensorConfig(noise=0.5).consts(H)
    assert half.fix_steps == one.fix_steps and half.fix_min == 0.15  # the period never shorter


# --- determinism, exactness and the truth ---------------------------------------------------


def _episode(config, scenario="expert", seed=0, n=4, steps=300):
    b = batch(n, scenario, config, seed)
    acts = np.random.default_rng(5).uniform(-1, 1, (steps, n, 2))
    return run(b, steps, acts, obs=lambda b: b.obs, reward=lambda b: b.reward,
               x=lambda b: b.sim.x, terms=lambda b: b.terms)  # fmt: skip


def test_noise_zero_is_the_exact_env_bit_for_bit():
    ref = _episode(None)
    cfg = EnvConfig().replace(
        sensors={"noise": 0.0, "dvl_dropout": 0.5, "sonar_clutter": 0.3, "heading_sigma_deg": 9},
        randomization={"inertia": [1.0, 1.0], "thrust": [1.0, 1.0]},
    )
    got = _episode(cfg)
    for k in ref:
        assert np.array_equal(ref[k], got[k]), k
    b = batch(2, config=cfg)
    assert not b.nav.keys.any() and not b.altimeter.keys.any()  # nothing drawn


def test_same_seed_same_noise_and_different_seed_different_noise():
    cfg = EnvConfig().replace(sensors={"noise": 1.0})
    a, b = _episode(cfg, "test_path"), _episode(cfg, "test_path")
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    c = _episode(cfg, "test_path", seed=100)  # a fixed scenario: same world, other noise
    assert not np.array_equal(a["obs"], c["obs"])


def test_truth_reward_and_sonar_reward_ignore_the_noise():
    # With fixed actions the motion does not depend on the observation: state, reward terms
    # (r_oa from the true distances included) and the Gauss-Markov current stay bit for bit.
    def go(cfg):
        b = batch(4, "expert", cfg)
        return run(b, 300, x=lambda b: b.sim.x, terms=lambda b: b.terms, obs=lambda b: b.obs,
                   r_oa=lambda b: b.r_oa, dist=lambda b: b.dist)  # fmt: skip

    ref = go(None)
    noisy = go(EnvConfig().replace(sensors={"noise": 2.0, "sonar_latency": True}))
    for k in ("x", "terms", "r_oa", "dist"):
        assert np.array_equal(ref[k], noisy[k]), k
    assert not np.array_equal(ref["obs"], noisy["obs"])


def test_observation_guidance_comes_from_the_estimate():
    b = batch(8, "expert", EnvConfig().replace(sensors={"noise": 2.0}))
    run(b, 50)
    lay = observation_layout(b.config)
    chi = lay.index("chi_err")
    est = np.clip(b.nav.track[:, gd.CHI_ERR] / math.pi, -1, 1).astype(np.float32)
    assert np.array_equal(b.obs[:, chi], est)
    assert not np.allclose(b.nav.track[:, gd.CHI_ERR], b.sim.track[:, gd.CHI_ERR], atol=1e-6)


def test_sonar_latency_shows_the_previous_scan():
    period = 10
    ref = batch(2, "deadend")
    lag = batch(2, "deadend", EnvConfig().replace(sensors={"sonar_latency": True}))
    assert lag.nav_consts.enabled and not lag.nav_consts.nav_on
    np.testing.assert_array_equal(ref.pooled, lag.pooled)  # the first scan shows itself
    previous = ref.pooled.copy()
    hit = False
    for _ in range(40):
        run(ref, period)
        run(lag, period)
        np.testing.assert_array_equal(lag.pooled, previous)
        hit |= not np.array_equal(previous, ref.pooled)
        previous = ref.pooled.copy()
    assert hit  # the image changed between scans, so the test could fail


def test_sonar_noise_corrupts_only_the_observed_image():
    cfg = only(sonar_sigma_m=0.05, sonar_sigma_frac=0.01, sonar_dropout=0.02, sonar_clutter=0.005)
    b = batch(2, "deadend", cfg)
    assert b.nav_consts.sonar_on
    out = np.empty(b.pooled.shape[1:])
    pool_closeness_kernel(b.nav.dist_meas[0], b.config.sonar.range_m, b.config.sonar.pool, out)
    np.testing.assert_array_equal(out, b.pooled[0])
    assert not np.array_equal(b.nav.dist_meas, b.dist)


# --- configuration ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "section, message",
    [
        ({"noise": -1}, "sensors.noise must be a finite number >= 0"),
        ({"dvl_dropout": 1.5}, "sensors.dvl_dropout is a probability"),
        ({"fix_period_s": 0}, "sensors.fix_period_s must be > 0"),
        ({"sonar_latency": 1}, "sonar_latency"),
        ({"fix_dropout": 2}, "sensors.fix_dropout is a probability"),
        ({"usbl_position": [1, 2]}, "sensors.usbl_position must be"),
        ({"fix_bearing_split": "yes"}, "fix_bearing_split"),
        ({"nosie": 1}, "nosie"),
    ],
)
def test_bad_sensor_config_is_one_clear_error(section, message):
    with pytest.raises((ConfigError, ValueError), match=message):
        from_dict(EnvConfig, {"sensors": section})


def test_make_and_make_vec_take_a_noise_level():
    import auv3d

    env = auv3d.make("beginner", noise=1.0)
    assert env.unwrapped.config.sensors.noise == 1.0
    env.close()
    venv = auv3d.make_vec(2, "beginner", noise=0.5, version="v1", seed=0)
    assert venv.config.sensors.noise == 0.5 and venv.config.version == "v1"
    obs = venv.reset()
    for _ in range(20):  # v1's residual autopilot flies on the estimate
        obs, reward, _, _ = venv.step(np.zeros((2, 2), dtype=np.float32))
    assert np.isfinite(obs).all() and np.isfinite(reward).all()
    core = venv.core
    lay = observation_layout(core.config)
    if "e" in lay.names:  # v1's cross-track error comes from the estimate too
        e_obs = obs[:, lay.index("e")] * core.config.observation.track_error_scale
        np.testing.assert_allclose(e_obs, np.clip(core.nav.track[:, gd.E], -5, 5), atol=1e-5)
    with pytest.raises(ValueError, match="noise must be a number >= 0"):
        auv3d.make("beginner", noise=-1)


def test_a_policy_recorded_before_the_usbl_model_keeps_its_fixes():
    """agents/robust was trained when a fix had a constant sigma and none were lost: its
    recorded [sensors] lacks the USBL fields, and loading it keeps that model."""
    from pathlib import Path

    from auv3d.policies.policy import load_policy

    agent = Path(__file__).resolve().parents[2] / "agents" / "robust" / "lambda0.5"
    s = load_policy(agent).env_config.sensors
    assert (s.fix_period_s, s.fix_sigma_m, s.fix_range_frac, s.fix_dropout) == (30.0, 1.0, 0.0, 0.0)
    assert SensorConfig().fix_range_frac == 0.01  # the defaults are the USBL model's


def test_a_run_recorded_before_the_usbl_model_retrains_with_its_fixes():
    """`reproduce --train` rebuilds a run from its train_config.toml: the recorded table is
    upgraded on that path too, while a user's partial [sensors] changes keep the defaults."""
    from pathlib import Path

    from auv3d.common.config import read_toml
    from auv3d.envs.config import env_dict

    toml = Path(__file__).resolve().parents[2] / "agents/robust/lambda0.5/train_config.toml"
    s = from_dict(EnvConfig, env_dict(read_toml(toml)["env"])).sensors
    assert (s.fix_period_s, s.fix_range_frac, s.fix_dropout) == (30.0, 0.0, 0.0)
    mine = from_dict(EnvConfig, env_dict({"sensors": {"noise": 1.0, "fix_sigma_m": 0.5}})).sensors
    assert mine.fix_range_frac == 0.01 and mine.fix_dropout == 0.1
