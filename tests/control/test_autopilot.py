"""autopilot.py: the LOS + PID baseline, unit behaviour and closed-loop targets on the
paper's test scenarios (spec §8), run through the batched simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv3d.control.autopilot import AutopilotGains, LOSAutopilot
from auv3d.sim import guidance as gd
from auv3d.sim.simulator import Simulator
from auv3d.world.scenarios import test_path as make_test_path
from auv3d.world.scenarios import test_path_current as make_test_path_current


def run_episode(scenario, max_steps: int = 4000):
    """The demo loop: autopilot on the simulator until DIST_END < 1 m or u >= length - 0.5."""
    sim = Simulator([scenario.path])
    sim.reset(0, scenario.x0, current=scenario.current, current_params=scenario.current_params)
    ap = LOSAutopilot(1)
    errors = []
    for _ in range(max_steps):
        tr = sim.track[0]
        action = ap(tr[gd.CHI_ERR : gd.CHI_ERR + 1], tr[gd.UPS_ERR : gd.UPS_ERR + 1],
                    sim.x[:, 11], sim.x[:, 10])  # fmt: skip
        assert np.all(np.abs(action) <= 1.0)
        sim.step(action * sim.model.params.fin_max)
        tr = sim.track[0]
        errors.append(math.hypot(tr[gd.E], tr[gd.H]))
        if tr[gd.DIST_END] < 1.0 or tr[gd.U] >= sim.paths.length[0] - 0.5:
            break
    return sim, np.array(errors), len(errors)


@pytest.mark.parametrize(
    ("make", "max_mean_error"),
    [(make_test_path, 1.0), (make_test_path_current, 1.5)],
    ids=["test_path", "test_path_current"],
)
def test_autopilot_follows_test_path(make, max_mean_error):
    scenario = make()
    sim, errors, steps = run_episode(scenario)
    assert steps < 4000  # ended by reaching the end, not the time limit
    assert sim.finite[0]
    final_distance = np.linalg.norm(sim.x[0, :3] - scenario.path.waypoints[-1])
    assert final_distance < 1.0
    assert errors.mean() <= max_mean_error
    assert abs(sim.x[0, 3]) < math.radians(10)  # no roll build-up


def test_current_scenario_has_the_specified_current():
    sc = make_test_path_current()
    assert sc.current == pytest.approx((0.75, math.pi / 4, math.pi / 6))
    assert make_test_path().current == (0.0, 0.0, 0.0)


def test_sign_conventions():
    """A positive course error (desired course to starboard) needs a negative rudder, which
    turns to starboard; likewise a positive elevation error needs a negative elevator (nose up)."""
    ap = LOSAutopilot(1)
    a = ap(np.array([0.2]), np.array([0.1]), np.zeros(1), np.zeros(1))
    assert a[0, 0] == pytest.approx(-2.0 * 0.2) and a[0, 1] == pytest.approx(-2.0 * 0.1)
    # Rate feedback: yawing to starboard (r > 0) adds positive (port) rudder
    ap.reset()
    a = ap(np.zeros(1), np.zeros(1), np.array([0.1]), np.array([-0.1]))
    assert a[0, 0] == pytest.approx(0.1) and a[0, 1] == pytest.approx(-0.1)


def test_integral_and_anti_windup():
    g = AutopilotGains()
    ap = LOSAutopilot(2, g, h=0.1)
    # vehicle 0 small error (unsaturated), vehicle 1 large error (saturated)
    chi = np.array([0.1, 2.0])
    for _ in range(10):
        a = ap(chi, np.zeros(2), np.zeros(2), np.zeros(2))
    assert ap.int_chi[0] == pytest.approx(10 * 0.1 * 0.1)
    assert ap.int_chi[1] == 0.0  # frozen while saturated
    assert a[1, 0] == -1.0  # clipped to the normalised range
    assert a[0, 0] == pytest.approx(-(g.K_p_chi * 0.1 + g.K_i_chi * 9 * 0.01))
    ap.reset(0)
    assert ap.int_chi[0] == 0.0


def test_gains_reject_bad_values():
    with pytest.raises(ValueError, match="K_p_chi"):
        AutopilotGains(K_p_chi=-1.0)
    with pytest.raises(ValueError, match="K_d_ups"):
        AutopilotGains(K_d_ups=float("nan"))
