"""vehicle.py: parameters, rigid-body and added mass, derived coefficients (spec §1)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from auv3d.vehicle.parameters import VehicleParams, added_mass_coefficients, mass_matrix

params_strategy = st.builds(
    VehicleParams,
    m=st.floats(1.0, 100.0),
    L=st.floats(0.5, 3.0),
    d=st.floats(0.05, 0.45),
    r_G=st.tuples(st.floats(-0.02, 0.02), st.floats(-0.02, 0.02), st.floats(0.0, 0.05)),
)


def lamb_k_factors(a: float, b: float, sqrt_eccentricity: bool = True):
    """Lamb's k-factors of a prolate spheroid, written out from spec §1 independently."""
    e2 = 1.0 - (b / a) ** 2
    e = math.sqrt(e2) if sqrt_eccentricity else e2  # the original's defect omitted the sqrt
    ln = math.log((1 + e) / (1 - e))
    alpha0 = 2 * (1 - e * e) / e**3 * (0.5 * ln - e)
    beta0 = 1 / (e * e) - (1 - e * e) / (2 * e**3) * ln
    k1 = alpha0 / (2 - alpha0)
    k2 = beta0 / (2 - beta0)
    kp = e**4 * (beta0 - alpha0) / ((2 - e * e) * (2 * e * e - (2 - e * e) * (beta0 - alpha0)))
    return k1, k2, kp


@given(params_strategy)
def test_mass_matrix_symmetric_positive_definite(p):
    M = p.mass_matrix()
    assert M.shape == (6, 6)
    np.testing.assert_allclose(M, M.T, atol=1e-14)
    assert np.linalg.eigvalsh(M).min() > 0.0


def test_mass_matrix_function_equals_method():
    np.testing.assert_array_equal(mass_matrix(), VehicleParams().mass_matrix())
    p = VehicleParams(m=20.0)
    np.testing.assert_array_equal(mass_matrix(p), p.mass_matrix())


def test_rigid_body_mass_structure():
    """M_RB = [[m I, -m S(r_G)], [m S(r_G), I_b]] (Fossen 2011 eq. 3.44), r_G = (0, 0, z_G)."""
    p = VehicleParams()
    m, z_G = p.m, p.r_G[2]
    M = p.rigid_body_mass()
    np.testing.assert_allclose(np.diag(M)[:3], [m, m, m])
    assert M[0, 4] == pytest.approx(m * z_G) and M[4, 0] == pytest.approx(m * z_G)
    assert M[1, 3] == pytest.approx(-m * z_G) and M[3, 1] == pytest.approx(-m * z_G)
    assert M[0, 5] == 0.0 and M[2, 3] == 0.0 and M[2, 4] == 0.0
    a, b = p.L / 2, p.d / 2
    I_x, I_y = 0.4 * m * b**2, 0.2 * m * (a**2 + b**2)
    # Parallel axes: I_b = I_g - m S(r_G)^2 adds m z_G^2 about x and y, nothing about z
    np.testing.assert_allclose(
        np.diag(M)[3:], [I_x + m * z_G**2, I_y + m * z_G**2, I_y], rtol=1e-14
    )
    np.testing.assert_allclose(p.inertia_co(), M[3:, 3:], rtol=1e-14)


def test_added_mass_from_spheroid_formulas():
    p = VehicleParams()
    a, b = p.L / 2, p.d / 2
    k1, k2, kp = lamb_k_factors(a, b)
    I_y = 0.2 * p.m * (a**2 + b**2)
    expected = [-p.m * k1, -p.m * k2, -p.m * k2, 0.0, -kp * I_y, -kp * I_y]
    np.testing.assert_allclose(added_mass_coefficients(p), expected, rtol=1e-12)
    np.testing.assert_allclose(np.diag(p.added_mass()), -np.array(expected), rtol=1e-12)
    np.testing.assert_allclose(p.mass_matrix() - p.rigid_body_mass(), p.added_mass())
    # The test discriminates: without the square root (spec §10.2) surge added mass differs a lot
    k1_bad = lamb_k_factors(a, b, sqrt_eccentricity=False)[0]
    assert abs(k1_bad - k1) / k1 > 0.5


@pytest.mark.parametrize(
    ("a_over_b", "k1", "k2", "kp"),
    [  # Lamb (1932), tabulated in Newman (1977) / Fossen (2011) Table 6.x
        (2.0, 0.209, 0.702, 0.240),
        (3.0, 0.122, 0.803, 0.465),
        (5.0, 0.059, 0.895, 0.701),
        (8.0, 0.029, 0.945, 0.840),
        (10.0, 0.021, 0.960, 0.883),
    ],
)
def test_added_mass_matches_lamb_table(a_over_b, k1, k2, kp):
    p = VehicleParams(L=1.0, d=1.0 / a_over_b)
    X = added_mass_coefficients(p)
    I = p.inertia_cg()
    assert -X[0] / p.m == pytest.approx(k1, abs=3e-3)
    assert -X[1] / p.m == pytest.approx(k2, abs=3e-3)
    assert -X[2] / p.m == pytest.approx(k2, abs=3e-3)
    assert -X[4] / I[1, 1] == pytest.approx(kp, abs=3e-3)
    assert -X[5] / I[2, 2] == pytest.approx(kp, abs=3e-3)


def test_added_mass_sphere_limit():
    """A sphere has k1 = k2 = 1/2 and no rotational added mass."""
    p = VehicleParams(L=1.0, d=0.999)
    X = added_mass_coefficients(p)
    np.testing.assert_allclose(-X[:3] / p.m, 0.5, atol=2e-3)
    assert abs(X[4]) < 1e-3 * p.inertia_cg()[1, 1]


def test_weight_buoyancy():
    p = VehicleParams()
    assert p.W == pytest.approx(18.0 * 9.81)
    assert p.B - p.W == pytest.approx(1.0)
    assert VehicleParams(net_buoyancy=0.0).B == VehicleParams(net_buoyancy=0.0).W
    assert p.fin_max == pytest.approx(math.radians(30.0))


def test_lift_and_control_coefficients_from_spec():
    p = VehicleParams()
    k = p.coefficients()
    fin = p.rho * p.C_LF * p.S_fin  # 19.2
    Z_uwb = -0.5 * 1000 * math.pi * 0.075**2 * 1.24
    M_uwb = -(-0.65 * 1.08 + 0.4) * Z_uwb
    assert k.Z_uw == pytest.approx(Z_uwb - fin)
    assert k.Y_uv == pytest.approx(Z_uwb - fin)
    assert k.M_uw == pytest.approx(M_uwb + 0.4 * -fin)
    assert k.N_uv == pytest.approx(-M_uwb - 0.4 * -fin)
    assert k.Y_ur == pytest.approx(0.4 * fin)
    assert k.N_ur == pytest.approx(-0.4 * 0.4 * fin)
    assert k.Z_uq == pytest.approx(-0.4 * fin)
    assert k.M_uq == pytest.approx(-0.4 * 0.4 * fin)
    assert (k.Y_uudr, k.N_uudr) == pytest.approx((fin, -0.4 * fin))
    assert (k.Z_uuds, k.M_uuds) == pytest.approx((-fin, -0.4 * fin))
    assert k.z_G == 0.01 and k.W - k.B == pytest.approx(-1.0)
    np.testing.assert_allclose([k.A_u, k.A_v, k.A_q], -added_mass_coefficients(p)[[0, 1, 4]])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"m": float("nan")}, "VehicleParams.m"),
        ({"X_u": float("inf")}, "VehicleParams.X_u"),
        ({"m": -1.0}, "VehicleParams.m"),
        ({"d": 2.0}, "smaller than L"),
        ({"r_G": (0.0, 0.01)}, "r_G"),
        ({"r_G": (0.0, 0.0, float("nan"))}, "r_G"),
        ({"T_f": -0.1}, "T_f"),
    ],
)
def test_params_reject_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        VehicleParams(**kwargs)


def test_params_frozen_and_hashable():
    p = VehicleParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.m = 1.0  # type: ignore[misc]
    assert hash(p) == hash(VehicleParams()) and p == VehicleParams()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"d": 1e-300}, r"d must be smaller than L, in \[0.01 L, 0.9999 L\]"),  # e = 1: log(x/0)
        # one ulp below L: e ~ 1e-8, and Lamb's k-factors cancel into an added mass of +18 kg
        ({"d": math.nextafter(1.08, 0)}, r"d must be smaller than L, in \[0.01 L, 0.9999 L\]"),
        ({"fin_max_deg": 1e-300}, r"fin_max_deg must be in \[1, 90\]"),
        ({"fin_max_deg": 1e300}, r"fin_max_deg must be in \[1, 90\]"),
    ],
)
def test_extreme_values_that_divided_by_zero_are_refused(kwargs, match):
    """Issue 21's hostile rerun: these raised ZeroDivisionError when an env was built, or
    (near a sphere) gave added masses of the wrong sign."""
    with pytest.raises(ValueError, match=match):
        VehicleParams(**kwargs)
