"""The navigation bound and success on the estimate (auv3d.analysis.navigation), on recorded
episodes whose estimate is the truth shifted by a known error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv3d.analysis.navigation import (
    end_normal_error,
    estimate_success,
    navigation_bound,
    navigation_summary,  # fmt: skip
    reachable_radius,
    setting_config,
)
from auv3d.analysis.rollout import Rollout

WAYPOINTS = np.array([[0.0, 0.0, 0.0], [20.0, 0.0, 0.0], [40.0, 0.0, 0.0]])


def rollout(offset, end_reason="end_of_path", x_end=40.0, step=0.75) -> Rollout:
    """A straight run along north to x_end, sampled every `step` m, with the estimate the
    truth + `offset` (3,)."""
    n = int(x_end / step) + 1
    x = np.zeros((n, 12))
    x[:, 0] = np.linspace(0.0, x_end, n)
    meas = np.zeros((n, 15))
    meas[:, :3] = x[:, :3] + np.asarray(offset)
    z = np.zeros(n)
    return Rollout(scenario="t", waypoints=WAYPOINTS, t=z, x=x, fins=np.zeros((n, 2)),
                   action=np.zeros((n, 2)), thrust=z, v_c_n=np.zeros((n, 3)),
                   track=np.zeros((n, 10)), meas=meas, meta={"end_reason": end_reason})  # fmt: skip


def test_only_the_error_across_the_path_counts():
    assert end_normal_error(rollout([5.0, 0.0, 0.0])) == pytest.approx(0.0)  # along the path
    assert end_normal_error(rollout([5.0, 0.6, 0.8])) == pytest.approx(1.0)
    ros = [rollout([0.0, 0.5, 0.0]), rollout([3.0, 0.0, 0.9]), rollout([0.0, 1.2, 0.0]),
           rollout([0.0, 0.0, -1.5])]  # fmt: skip
    assert navigation_bound(ros, 1.0) == 0.5
    with pytest.raises(ValueError, match="at least one"):
        navigation_bound([], 1.0)


def test_success_on_the_estimate_between_samples_and_never_after_a_collision():
    # estimated samples 0.9 m apart straddle the goal 0.45 m before and after it, 0.9 m
    # across: both lie 1.006 m from it, the nearest approach between them 0.9 m
    ro = rollout([0.85, 0.9, 0.0], x_end=39.6, step=0.9)
    d = np.linalg.norm(ro.meas[:, :3] - WAYPOINTS[-1], axis=1)
    assert d.min() > 1.0
    assert estimate_success(ro, 1.0)
    assert not estimate_success(rollout([0.0, 1.1, 0.0]), 1.0)
    assert not estimate_success(rollout([0.0, 0.0, 0.0], end_reason="collision"), 1.0)
    s = navigation_summary([ro, rollout([0.0, 1.1, 0.0])], 1.0)
    assert s["estimate_success_rate"] == 0.5 and s["navigation_bound"] == 0.5
    assert s["final_nav_error_m"] == pytest.approx((np.hypot(0.85, 0.9) + 1.1) / 2)  # median


def test_a_setting_keeps_the_vehicles_own_processing():
    """The robustness study and terminal.py fly a policy at a setting's sensor models, but
    with the sonar processing it was trained with (despeckling, seabed removal and its
    clearance): a policy trained with seabed removal was flown without it before."""
    from auv3d.envs.config import default_env_config
    from auv3d.sensors.navigation import PROCESSING_FIELDS, SETTINGS

    trained = default_env_config("v1").replace(
        sensors={"sonar_persistence_m": 3.0, "sonar_floor_m": 16.0, "sonar_floor_clear_m": 4.0,
                 "sonar_floor_slope_deg": 30.0, "fix_period_s": 30.0})  # fmt: skip
    for setting in SETTINGS:
        cfg = setting_config(trained, setting)
        for name in PROCESSING_FIELDS:
            assert getattr(cfg.sensors, name) == getattr(trained.sensors, name), (setting, name)
        assert cfg.sensors.noise == SETTINGS[setting]["noise"]
    assert setting_config(trained, "1").sensors.fix_period_s != 30.0  # the models: the setting's
    assert setting_config(None, "0").sensors.sonar_floor_m == 0.0


def test_the_reachable_bound_takes_the_end_margin_off_the_radius():
    """The truth must enter the 1 m ball short of the plane 0.5 m before the goal, where the
    ball is sqrt(1 - 0.25) = 0.866 m wide across the path: errors of 0.8 and 0.95 m are both
    under the navigation bound's 1 m, only the first under the reachable 0.866 m."""
    assert reachable_radius(1.0, 0.5) == pytest.approx(math.sqrt(0.75))
    assert reachable_radius(1.0, 0.0) == 1.0 and reachable_radius(1.0, 1.5) == 0.0
    ros = [rollout([0.0, 0.8, 0.0]), rollout([0.0, 0.0, 0.95]), rollout([2.0, 0.0, 0.0]),
           rollout([0.0, 1.2, 0.0])]  # fmt: skip
    s = navigation_summary(ros, 1.0, end_margin=0.5)
    assert s["navigation_bound"] == 0.75 and s["reachable_bound"] == 0.5
    assert navigation_summary(ros, 1.0)["reachable_bound"] == 0.75  # no margin: the same


def test_the_reachable_radius_is_where_a_straight_pass_can_still_succeed():
    """The episode rules themselves (`sim.episode.episode_end`), on a straight pass along the
    path's end tangent at a lateral offset d, sampled every 1 mm: success comes before the end
    of the path exactly for d under the reachable radius."""
    from auv3d.sim.episode import SUCCESS, EpisodeConfig, episode_end

    c = EpisodeConfig().consts()
    r = reachable_radius(c.success_radius, c.end_margin)
    length = 40.0
    for d in (r - 0.01, r + 0.01):
        reason = 0
        for s in np.arange(30.0, length, 0.001):
            reason = episode_end(False, False, math.hypot(d, length - s), s, length, 0, 0.0, c)
            if reason:
                break
        assert (reason == SUCCESS) == (d < r), d
