"""The navigation bound and success on the estimate (auv3d.analysis.navigation), on recorded
episodes whose estimate is the truth shifted by a known error."""

from __future__ import annotations

import numpy as np
import pytest

from auv3d.analysis.navigation import (
    end_normal_error,
    estimate_success,
    navigation_bound,
    navigation_summary,  # fmt: skip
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
