"""actuators.py: fin servo low-pass and the PI surge-speed controller (spec §1)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from auv3d.vehicle.actuators import SpeedController, fin_filter_gain, fin_lowpass, speed_pi

FIN_MAX = math.radians(30.0)


def test_fin_filter_gain():
    assert fin_filter_gain(0.1, 0.2) == pytest.approx(1 / 3)
    assert fin_filter_gain(0.1, 0.0) == 1.0  # no servo lag


@pytest.mark.parametrize("cmd", [0.3, -0.2, 1.0, -5.0])
def test_fin_lowpass_converges_to_clipped_command(cmd):
    target = min(max(cmd, -FIN_MAX), FIN_MAX)
    a = fin_filter_gain(0.1, 0.2)
    delta = 0.0
    history = []
    for _ in range(60):
        delta = fin_lowpass(delta, cmd, a, FIN_MAX)
        history.append(delta)
    # Exact discrete first-order response: delta_k = target (1 - (1 - a)^k)
    k = np.arange(1, 61)
    np.testing.assert_allclose(history, target * (1 - (1 - a) ** k), rtol=1e-12, atol=1e-15)
    assert delta == pytest.approx(target, abs=1e-9)
    assert max(abs(d) for d in history) <= FIN_MAX


def test_fin_lowpass_time_constant():
    """With a small step the response reaches 1 - 1/e of the command after T_f."""
    h, T_f, cmd = 1e-3, 0.2, 0.4
    a = fin_filter_gain(h, T_f)
    delta = 0.0
    for _ in range(round(T_f / h)):
        delta = fin_lowpass(delta, cmd, a, FIN_MAX)
    assert delta / cmd == pytest.approx(1 - math.exp(-1), rel=5e-3)


@given(
    st.floats(-1.0, 4.0),  # u
    st.floats(-2.0, 2.0),  # integral
    st.floats(0.01, 0.5),  # h
)
def test_speed_pi_thrust_fraction_in_unit_interval(u, integral, h):
    frac, new_integral = speed_pi(u, integral, 1.5, 2.0, 1.5, 2.0, h)
    assert 0.0 <= frac <= 1.0
    e = min(max((1.5 - u) / 2.0, -1.0), 1.0)
    out = 2.0 * e + 1.5 * integral
    assert frac == pytest.approx(min(max(out, 0.0), 1.0))
    # Anti-windup: integrate only while |out| < 1
    if abs(out) >= 1.0:
        assert new_integral == integral
    else:
        assert new_integral == pytest.approx(integral + e * h)


def test_speed_pi_anti_windup_cases():
    # At rest: e = 0.75, out = 1.5 >= 1 -> saturated full thrust, integral frozen
    frac, integral = speed_pi(0.0, 0.0, 1.5, 2.0, 1.5, 2.0, 0.1)
    assert frac == 1.0 and integral == 0.0
    # Close to the set point: out = 0.1, integral grows by e h = 0.005
    frac, integral = speed_pi(1.4, 0.0, 1.5, 2.0, 1.5, 2.0, 0.1)
    assert frac == pytest.approx(0.1) and integral == pytest.approx(0.005)
    # Far too fast: out <= -1, thrust zero, integral frozen
    frac, integral = speed_pi(5.0, -0.3, 1.5, 2.0, 1.5, 2.0, 0.1)
    assert frac == 0.0 and integral == -0.3


def test_speed_pi_integral_stays_bounded_during_long_saturation():
    integral = 0.0
    for _ in range(1000):  # vehicle stuck at rest: error saturated for 100 s
        frac, integral = speed_pi(0.0, integral, 1.5, 2.0, 1.5, 2.0, 0.1)
        assert frac == 1.0
    assert integral == 0.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"u_d": 0.0}, "u_d"),
        ({"K_p": -1.0}, "K_p"),
        ({"K_i": float("nan")}, "K_i"),
        ({"error_scale": 0.0}, "error_scale"),
    ],
)
def test_speed_controller_rejects_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SpeedController(**kwargs)
