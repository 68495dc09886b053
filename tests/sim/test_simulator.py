"""simulator.py: the batched core, N vehicles in one compiled step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv3d.sim import guidance as gd
from auv3d.sim.simulator import Simulator
from auv3d.vehicle import dynamics as dy
from auv3d.vehicle.actuators import fin_filter_gain, fin_lowpass, speed_pi
from auv3d.vehicle.current import CurrentParams, current_velocity_ned
from auv3d.world.path import QPMIPath, random_waypoints
from auv3d.world.scenarios import TEST_PATH_WAYPOINTS

FIN_MAX = math.radians(30.0)


def _setups(seed: int, N: int):
    """Per-vehicle path, start state, current and current parameters."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(N):
        path = QPMIPath(random_waypoints(rng, n=int(rng.integers(3, 8))))
        x0 = np.zeros(12)
        x0[:3] = rng.normal(0, 3, 3)
        x0[3:6] = rng.uniform(-0.3, 0.3, 3)
        x0[6:] = rng.uniform(-0.2, 0.2, 6) + [1.0, 0, 0, 0, 0, 0]
        current = (rng.uniform(0.5, 1.0), rng.uniform(-3, 3), rng.uniform(-0.7, 0.7))
        params = CurrentParams() if i % 2 else None  # half Gauss-Markov, half constant
        out.append((path, x0, current, params))
    return out


def test_batch_equals_single_vehicle_simulators():
    N, steps = 5, 80
    setups = _setups(0, N)
    batch = Simulator([s[0] for s in setups])
    singles = [Simulator([s[0]]) for s in setups]
    for i, (_, x0, current, params) in enumerate(setups):
        batch.reset(i, x0, current=current, current_params=params)
        singles[i].reset(0, x0, current=current, current_params=params)
    rng = np.random.default_rng(1)
    for _ in range(steps):
        cmd = rng.uniform(-1.2, 1.2, (N, 2)) * FIN_MAX
        xi = rng.standard_normal(N)
        batch.step(cmd, xi)
        for i, sim in enumerate(singles):
            sim.step(cmd[i : i + 1], xi[i : i + 1])
    for i, sim in enumerate(singles):
        for name in ("x", "fins", "integral", "tau", "V_c", "v_c_n", "v_n", "track", "finite"):
            np.testing.assert_array_equal(getattr(batch, name)[i], getattr(sim, name)[0], name)
    assert np.ptp(batch.x[:, 0]) > 1.0  # the vehicles did different things


def test_same_inputs_same_rollout():
    def run():
        ((path, x0, current, params),) = _setups(4, 1)
        sim = Simulator([path])
        sim.reset(0, x0, current=current, current_params=CurrentParams())
        rng = np.random.default_rng(9)
        for _ in range(50):
            sim.step(np.array([[0.1, -0.1]]), rng.standard_normal(1))
        return sim.x.copy(), sim.V_c.copy()

    (x1, v1), (x2, v2) = run(), run()
    np.testing.assert_array_equal(x1, x2)
    np.testing.assert_array_equal(v1, v2)


def test_step_is_servo_pi_then_rk4():
    """One simulator step = fin low-pass, PI thrust, then dynamics.rk4_step with the current
    of the previous step (the single-vehicle contract)."""
    ((path, x0, current, _),) = _setups(2, 1)
    sim = Simulator([path])
    sim.reset(0, x0, current=current)
    a = fin_filter_gain(0.1, 0.2)
    cmd = np.array([[0.4, -2.0]])  # elevator command beyond the limit: clipped
    for _ in range(5):
        x, fins, v_c = sim.x[0].copy(), sim.fins[0].copy(), sim.v_c_n[0].copy()
        integral = sim.integral[0]
        sim.step(cmd)
        exp_fins = [fin_lowpass(fins[0], 0.4, a, FIN_MAX), fin_lowpass(fins[1], -2.0, a, FIN_MAX)]
        np.testing.assert_allclose(sim.fins[0], exp_fins, rtol=1e-15)
        frac, exp_int = speed_pi(x[6], integral, 1.5, 2.0, 1.5, 2.0, 0.1)
        np.testing.assert_allclose(sim.tau[0], [14.0 * frac, *exp_fins], rtol=1e-15)
        assert sim.integral[0] == pytest.approx(exp_int)
        np.testing.assert_allclose(sim.x[0], dy.rk4_step(x, sim.tau[0], v_c, h=0.1), atol=1e-12)
        # v_n is the NED velocity of the new state in the current
        np.testing.assert_allclose(
            sim.v_n[0], dy.state_derivative(sim.x[0], sim.tau[0], sim.v_c_n[0])[:3], atol=1e-12
        )
    assert np.abs(sim.fins).max() <= FIN_MAX


def test_cruise_speed_reached(straight_path):
    sim = Simulator([straight_path])
    sim.reset(0, np.zeros(12))
    for _ in range(600):
        sim.step(np.zeros((1, 2)))
    assert sim.x[0, 6] == pytest.approx(sim.speed.u_d, abs=0.01)
    assert 0.0 < sim.tau[0, 0] < 14.0  # not saturated at the set point
    assert sim.track[0, gd.U] > 50.0


def test_gauss_markov_current_in_simulator(straight_path):
    sim = Simulator([straight_path])
    alpha, beta = 0.4, -0.3
    sim.reset(0, np.zeros(12), current=(0.75, alpha, beta), current_params=CurrentParams())
    np.testing.assert_allclose(sim.v_c_n[0], current_velocity_ned(0.75, alpha, beta))
    rng = np.random.default_rng(0)
    speeds = []
    for _ in range(300):
        sim.step(np.zeros((1, 2)), rng.standard_normal(1))
        speeds.append(sim.V_c[0])
        np.testing.assert_allclose(sim.v_c_n[0], current_velocity_ned(sim.V_c[0], alpha, beta),
                                   atol=1e-15)  # fmt: skip
    assert 0.5 <= min(speeds) and max(speeds) <= 1.0 and np.std(speeds) > 0.0


def test_non_finite_state_flags_instead_of_raising():
    sim = Simulator([QPMIPath(TEST_PATH_WAYPOINTS)] * 3)
    for i in range(3):
        sim.reset(i, np.r_[np.zeros(6), 1.0, np.zeros(5)])
    sim.x[1, 6] = 1e160  # diverged vehicle (u^2 overflows)
    sim.step(np.zeros((3, 2)))
    assert sim.finite.tolist() == [True, False, True]
    assert np.isfinite(sim.x[[0, 2]]).all()
    sim.reset(1, np.zeros(12))
    assert sim.finite.all()


def test_reset_clears_vehicle_state(straight_path):
    sim = Simulator([straight_path, straight_path])
    for i in range(2):
        sim.reset(i, np.zeros(12))
    for _ in range(20):
        sim.step(np.full((2, 2), 0.3))
    before_other = sim.x[1].copy()
    x0 = np.r_[3.0, 1.0, 0.5, np.zeros(9)]
    sim.reset(0, x0)
    np.testing.assert_array_equal(sim.x[0], x0)
    assert not sim.fins[0].any() and sim.integral[0] == 0.0 and not sim.tau[0].any()
    np.testing.assert_array_equal(sim.x[1], before_other)  # the other vehicle untouched
    assert sim.track[0, gd.U] == pytest.approx(3.0)  # progress searched afresh from u = 0
    assert sim.track[0, gd.E] == pytest.approx(1.0) and sim.track[0, gd.H] == pytest.approx(0.5)


@pytest.mark.parametrize("x0", [np.zeros(11), np.r_[np.nan, np.zeros(11)]])
def test_reset_rejects_bad_state(x0, straight_path):
    with pytest.raises(ValueError, match="x0"):
        Simulator([straight_path]).reset(0, x0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"h": 0.0}, "step h"), ({"h": float("nan")}, "step h"), ({"lookahead": -1.0}, "lookahead")],
)
def test_constructor_rejects_bad_values(kwargs, match, straight_path):
    with pytest.raises(ValueError, match=match):
        Simulator([straight_path], **kwargs)
