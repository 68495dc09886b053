"""The vehicle: parameters of the 6-DOF AUV model and its constant matrices.

``docs/model.md`` §1 (adapted from da Silva et al. 2007 by Havenstrøm et al. 2020); equations
from Fossen (2011). Origin of {b} at the centre of buoyancy CO; SNAME notation throughout.

`VehicleParams` holds the physical numbers a user may change; `VehicleParams.coefficients()`
derives everything the compiled dynamics need (mass matrix inverse, added mass, lift and
control derivatives) once, as a flat NamedTuple of floats that numba passes by value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

__all__ = [
    "Coefficients",
    "VehicleParams",
    "added_mass_coefficients",
    "mass_matrix",
]


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


@dataclass(frozen=True)
class VehicleParams:
    """Physical parameters of the AUV (model §1). SI units; defaults are the original's."""

    m: float = 18.0
    """Mass [kg]."""
    g: float = 9.81
    """Gravitational acceleration [m/s^2]."""
    net_buoyancy: float = 1.0
    """B - W [N]; positive floats the vehicle up on power loss."""
    L: float = 1.08
    """Hull length [m] (spheroid major axis)."""
    d: float = 0.15
    """Hull diameter [m] (spheroid minor axis)."""
    r_G: tuple[float, float, float] = (0.0, 0.0, 0.01)
    """Centre of gravity relative to CO in {b} [m] (1 cm below: restoring roll and pitch)."""
    rho: float = 1000.0
    """Water density [kg/m^3]."""

    # Linear damping [N/(m/s)], [N/(rad/s)], [Nm/(m/s)], [Nm/(rad/s)]
    X_u: float = -2.4
    Y_v: float = -23.0
    Y_r: float = 11.5
    Z_w: float = -23.0
    Z_q: float = -11.5
    K_p: float = -0.3
    M_w: float = 3.1
    M_q: float = -9.7
    N_v: float = -3.1
    N_r: float = -9.7

    # Quadratic damping, multiplied by |velocity| * velocity
    X_uu: float = -2.4
    Y_vv: float = -80.0
    Y_rr: float = 0.3
    Z_ww: float = -80.0
    Z_qq: float = -0.3
    K_pp: float = -6e-4
    M_ww: float = 1.5
    M_qq: float = -9.1
    N_vv: float = -1.5
    N_rr: float = -9.1

    # Lift (body and fins)
    C_LB: float = 1.24
    """Body lift coefficient [-]."""
    C_LF: float = 3.0
    """Fin lift coefficient [-]."""
    S_fin: float = 64e-4
    """Fin planform area [m^2]."""
    x_b: float = -0.4
    """Longitudinal position of the body-lift centre [m]."""
    x_fin: float = -0.4
    """Longitudinal position of the fins [m]."""

    # Actuators
    thrust_max: float = 14.0
    """Maximum propeller thrust [N] (0 <= T <= thrust_max)."""
    fin_max_deg: float = 30.0
    """Rudder and elevator saturation [deg]."""
    T_f: float = 0.2
    """Fin servo first-order time constant [s]."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
                raise ValueError(f"VehicleParams.{f.name} must be finite, got {value!r}")
        if len(self.r_G) != 3:
            raise ValueError(f"VehicleParams.r_G must have 3 components, got {self.r_G!r}")
        for name in ("m", "g", "L", "d", "rho", "S_fin", "thrust_max", "fin_max_deg"):
            if getattr(self, name) <= 0:
                raise ValueError(f"VehicleParams.{name} must be > 0, got {getattr(self, name)}")
        if self.T_f < 0:
            raise ValueError(f"VehicleParams.T_f must be >= 0, got {self.T_f}")
        if not 0.01 * self.L <= self.d <= 0.9999 * self.L:  # Lamb's k-factors (e = 0 or 1 divide)
            raise ValueError(f"VehicleParams.d must be smaller than L, in [0.01 L, 0.9999 L] "
                             f"(a spheroid), got d = {self.d} m, L = {self.L} m")  # fmt: skip
        if not 1.0 <= self.fin_max_deg <= 90.0:  # fins and the observation divide by it
            raise ValueError(f"VehicleParams.fin_max_deg must be in [1, 90], got "
                             f"{self.fin_max_deg}")  # fmt: skip

    @property
    def W(self) -> float:
        """Weight [N]."""
        return self.m * self.g

    @property
    def B(self) -> float:
        """Buoyancy [N]."""
        return self.W + self.net_buoyancy

    @property
    def fin_max(self) -> float:
        """Fin saturation [rad]."""
        return math.radians(self.fin_max_deg)

    def inertia_cg(self) -> np.ndarray:
        """Inertia about CG [kg m^2] of a uniform spheroid.

        I_x = 2/5 m b^2, I_y = I_z = 1/5 m (a^2 + b^2).
        """
        a, b = self.L / 2, self.d / 2
        I_x = 2.0 / 5.0 * self.m * b**2
        I_yz = 1.0 / 5.0 * self.m * (a**2 + b**2)
        return np.diag([I_x, I_yz, I_yz])

    def inertia_co(self) -> np.ndarray:
        """Inertia about CO: I_b = I_g - m S(r_G)^2 (parallel axes, Fossen 2011 eq. 3.35)."""
        S = _skew(np.asarray(self.r_G, dtype=float))
        return self.inertia_cg() - self.m * S @ S

    def rigid_body_mass(self) -> np.ndarray:
        """M_RB at CO = H(r_G)^T diag(m, m, m, I_g) H(r_G). Fossen (2011) eq. 3.44."""
        H = np.eye(6)
        H[:3, 3:] = _skew(np.asarray(self.r_G, dtype=float)).T
        M_cg = np.zeros((6, 6))
        M_cg[:3, :3] = self.m * np.eye(3)
        M_cg[3:, 3:] = self.inertia_cg()
        return H.T @ M_cg @ H

    def added_mass(self) -> np.ndarray:
        """M_A = -diag(X_udot, Y_vdot, Z_wdot, K_pdot, M_qdot, N_rdot) (spheroid, Lamb's k)."""
        return np.diag(-added_mass_coefficients(self))

    def mass_matrix(self) -> np.ndarray:
        """M = M_RB + M_A (symmetric positive definite)."""
        return self.rigid_body_mass() + self.added_mass()

    def coefficients(self) -> Coefficients:
        """Everything the compiled dynamics need, derived once from these parameters."""
        return _coefficients(self)


def added_mass_coefficients(p: VehicleParams) -> np.ndarray:
    """Hydrodynamic derivatives [X_udot, Y_vdot, Z_wdot, K_pdot, M_qdot, N_rdot] of a prolate
    spheroid from Lamb's k-factors (Fossen 2011 §6.4; model §1). The eccentricity takes the
    square root (the original code omitted it, model §10.2)."""
    a, b = p.L / 2, p.d / 2
    e = math.sqrt(1.0 - (b / a) ** 2)
    log_term = math.log((1 + e) / (1 - e))
    alpha0 = 2 * (1 - e**2) / e**3 * (0.5 * log_term - e)
    beta0 = 1 / e**2 - (1 - e**2) / (2 * e**3) * log_term
    k1 = alpha0 / (2 - alpha0)
    k2 = beta0 / (2 - beta0)
    k_prime = e**4 * (beta0 - alpha0) / ((2 - e**2) * (2 * e**2 - (2 - e**2) * (beta0 - alpha0)))
    I = p.inertia_cg()
    return np.array([-p.m * k1, -p.m * k2, -p.m * k2, 0.0, -k_prime * I[1, 1], -k_prime * I[2, 2]])


def mass_matrix(p: VehicleParams | None = None) -> np.ndarray:
    """System inertia matrix M = M_RB + M_A at CO."""
    return (p or VehicleParams()).mass_matrix()


class Coefficients(NamedTuple):
    """Derived model constants, flat floats for the numba kernels (see `VehicleParams`).

    Lift derivatives follow the model §1 table; `*_lift` entries multiply |u| and enter the
    damping forces with the sign given there (they are already dissipative where they should be).
    """

    m: float
    W: float
    B: float
    x_G: float
    y_G: float
    z_G: float
    # Inertia about CO, I_b (row-major 3x3)
    Ib_xx: float
    Ib_xy: float
    Ib_xz: float
    Ib_yx: float
    Ib_yy: float
    Ib_yz: float
    Ib_zx: float
    Ib_zy: float
    Ib_zz: float
    # Added-mass diagonal blocks A11 = diag(-X_udot, -Y_vdot, -Z_wdot), A22 = diag(-K_pdot, ...)
    A_u: float
    A_v: float
    A_w: float
    A_p: float
    A_q: float
    A_r: float
    # Linear damping
    X_u: float
    Y_v: float
    Y_r: float
    Z_w: float
    Z_q: float
    K_p: float
    M_w: float
    M_q: float
    N_v: float
    N_r: float
    # Quadratic damping
    X_uu: float
    Y_vv: float
    Y_rr: float
    Z_ww: float
    Z_qq: float
    K_pp: float
    M_ww: float
    M_qq: float
    N_vv: float
    N_rr: float
    # Body + fin lift, multiplied by |u|
    Y_uv: float
    Y_ur: float
    Z_uw: float
    Z_uq: float
    M_uw: float
    M_uq: float
    N_uv: float
    N_ur: float
    # Fin control derivatives, multiplied by u^2 delta
    Y_uudr: float
    N_uudr: float
    Z_uuds: float
    M_uuds: float


def _coefficients(p: VehicleParams) -> Coefficients:
    # Body lift (model §1, da Silva 2007)
    Z_uwb = -0.5 * p.rho * math.pi * (p.d / 2) ** 2 * p.C_LB
    M_uwb = -(-0.65 * p.L - p.x_b) * Z_uwb
    Y_uvb = Z_uwb
    N_uvb = -M_uwb
    # Fin lift
    fin = p.rho * p.C_LF * p.S_fin
    Y_uvf = -fin
    N_uvf = p.x_fin * Y_uvf
    Y_urf = -p.x_fin * fin
    N_urf = p.x_fin * Y_urf
    Z_uwf = -fin
    M_uwf = -p.x_fin * Z_uwf
    Z_uqf = p.x_fin * fin
    M_uqf = -p.x_fin * Z_uqf
    # Fin control
    Y_uudr = fin
    N_uudr = p.x_fin * Y_uudr
    Z_uuds = -fin
    M_uuds = -p.x_fin * Z_uuds

    I_b = p.inertia_co()
    A = -added_mass_coefficients(p)
    return Coefficients(
        p.m, p.W, p.B, *(float(c) for c in p.r_G),
        *(float(c) for c in I_b.ravel()),
        *(float(c) for c in A),
        p.X_u, p.Y_v, p.Y_r, p.Z_w, p.Z_q, p.K_p, p.M_w, p.M_q, p.N_v, p.N_r,
        p.X_uu, p.Y_vv, p.Y_rr, p.Z_ww, p.Z_qq, p.K_pp, p.M_ww, p.M_qq, p.N_vv, p.N_rr,
        Y_uvb + Y_uvf, Y_urf, Z_uwb + Z_uwf, Z_uqf, M_uwb + M_uwf, M_uqf, N_uvb + N_uvf, N_urf,
        Y_uudr, N_uudr, Z_uuds, M_uuds,
    )  # fmt: skip
