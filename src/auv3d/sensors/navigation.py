"""Navigation: where the true state becomes what the vehicle believes about itself.

The observation is built from a *measured* state, never from the simulator's truth directly:
`measure_state` (exact sensing) or `navigate` (sensor models and a state estimate) fill, per
vehicle, the row

    meas[n] = [eta (6), nu_r (6), v_c^n (3)]   (NED position [m], Euler angles [rad],
                                                 velocities relative to the water [m/s],
                                                 rates [rad/s], NED current [m/s])

that `auv3d.envs.observation.observe_one` reads, beside the sonar image that
`auv3d.sensors.sonar` (and `auv3d.sensors.sonar_noise`) produce.

Exact sensing is the default (the paper's assumption: "all states, including the ocean
current, available for feedback"): `SensorConfig.noise = 0` draws nothing and the row is the
truth, bit for bit. With ``noise > 0`` every model below is on, its numbers (the *realistic*
values, `SensorConfig`'s defaults) multiplied by `noise`: 0 exact, 1 realistic, 2 twice as
bad (and the fix period doubled). A model is switched off on its own by setting its numbers
to 0. `SETTINGS` names the robustness study's settings, `STRESS_FIX` the sparse 30 s one.

Sensor models (1 sigma at noise = 1; datasheet-class values for a small AUV):

=================  ==========================================  ===============================
sensor             model                                        class of device, typical spec
=================  ==========================================  ===============================
AHRS attitude      white 0.2 deg roll/pitch, 0.5 deg heading;   MEMS AHRS (Xsens MTi-300,
                   bias: turn-on 0.1 / 1.0 deg, random walk     VectorNav VN-100 class): roll/
                   0.005 / 0.02 deg/sqrt(s)                     pitch 0.2-0.3 deg, heading
                                                                0.5-1 deg RMS dynamic
AHRS rates         white 0.05 deg/s; bias: turn-on 0.05 deg/s,  MEMS gyro: noise density
                   random walk 0.002 deg/s/sqrt(s)              ~0.01 deg/s/sqrt(Hz), in-run
                                                                bias ~10 deg/h
DVL bottom track   0.2 % of speed + 1 mm/s; 1 % of pings lost   600 kHz-1 MHz DVL (Nortek
                   (the last reading is held)                   DVL1000, Teledyne Pathfinder
                                                                class): +-0.2 % +-1 mm/s
DVL water track    0.5 % of speed + 5 mm/s (same pings)         water-track mode of the same:
                                                                ~+-0.5 % +-5 mm/s
depth              white 0.05 m                                 piezo-resistive pressure
                                                                sensor, 0.05 % of a 100 m FS
position fix       USBL from a surface transducer: every 5 s,   USBL (Sonardyne Micro-Ranger,
                   never faster than the two-way travel time    Evologics, HiPAP class): ~1 %
                   2 rho / c; sigma = max(0.3 m, 1 % of the     of the slant range; fixes
                   slant range rho) per horizontal axis;        every 2-10 s
                   10 % lost (`usbl_fix`)
sonar (per ray)    range: 0.05 m + 1 % of range; 2 % missed     multibeam forward-looking
                   returns; 0.5 % spurious returns at uniform   sonar (Tritech Gemini,
                   ranges; optional one-scan latency            Blueprint Oculus class)
=================  ==========================================  ===============================

Navigation (`navigate`, all batched in the compiled env step): attitude, rates and depth are
the AHRS's and the pressure sensor's readings, the heading corrected by the filter's estimate
of the AHRS heading bias; the water-relative velocity nu_r is the DVL's water track. The
horizontal position is dead reckoning, p += h/2 (v_prev + v) with v = R(Theta_estimated)
v_bottom-track, and a Kalman filter on the errors of [p_N, p_E, heading bias] blends in the
position fixes (`_nav_predict`, `_fix_update`). The heading bias must be in its state: a
constant bias turns the dead-reckoned velocity, so the position error it causes grows
linearly between fixes (a 1 deg bias: 0.8 m in 30 s at 1.5 m/s), not as a random walk; a
filter that treated it as white noise was overconfident, barely used the fixes and ended
expert episodes a median 2.6 m from the truth (0.6 m with the bias in the state; autopilot on
beginner at noise 1, 40 episodes seeded 5000 + i). The ocean current
is estimated by a per-axis Kalman filter on the difference of the two DVL modes,
z = R(Theta_measured) (v_bottom - v_water) = v_c^n + noise, with a random-walk current model
(process noise `current_process_sigma`), starting from the prior v_c^n = 0 (the vehicle does
not know the current at launch). The guidance errors the observation carries (chi_err,
upsilon_err, v1's e, h, distance to the end) are computed, in `auv3d.envs.core`, from this
estimated position and ground velocity; reward and episode rules keep the truth.

Random numbers are counter-based (`auv3d.sensors.counter_rng`), drawn inside the compiled
step: number `column` of step k is `normal(key, k NAV_DRAWS + column)` (the columns ATT ...
FIX below; the reset is step 0), and ray (a, b) of the scan at step k reads
`uniform(sonar_key, k R C + a C + b)`. The two keys (`NavArrays.keys`) come from one integer
drawn from the env's own generator at each reset, so the same seed gives the same noise
with any thread count, no buffer of draws is kept, and noise 0 draws nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from auv3d.sensors.counter_rng import normal, uniform
from auv3d.vehicle.rotations import rzyx_sincos, sin_cos_near, ssa

__all__ = [
    "MEASURED_DIM",
    "MEASURED_NAMES",
    "NAV_DRAWS",
    "NavArrays",
    "NavConsts",
    "SETTINGS",
    "STRESS_FIX",
    "SensorConfig",
    "measure_state",
    "nav_reset",
    "navigate",
    "navigate_arrays",
    "recorded_sensors",
    "sensor_setting",
]

MEASURED_NAMES = ("x_n", "y_n", "z_n", "phi", "theta", "psi", "u_r", "v_r", "w_r", "p", "q",
                  "r", "v_c_north", "v_c_east", "v_c_down")  # fmt: skip
MEASURED_DIM = len(MEASURED_NAMES)

# Numbers of one step's draws (counter k NAV_DRAWS + column): standard normals, then uniforms
ATT, RATE, BIAS, DVL_G, DVL_W, DEPTH, FIX = 0, 3, 6, 12, 15, 18, 19
DVL_LOST, FIX_LOST = 21, 22  # the uniforms: a DVL ping, a USBL reply lost
NAV_DRAWS = 23
DEG = math.pi / 180.0


MAX_NOISE = 10.0
"""Largest noise level: ten times the realistic sensors (the estimate is meaningless well
before; a level of 1e300 would overflow the observation)."""
MAX_MODEL_VALUE = 1e3
"""Largest value of any one sensor model's number (sigma [deg, m, m/s, -], rate, ...)."""
MAX_EXTENT_M = 1e6
"""Largest |coordinate| [m] of the USBL transducer."""
BOOL_FIELDS = ("fix_bearing_split", "sonar_latency")
SOUND_SPEED = 1500.0
"""Speed of sound in sea water [m/s] (1450-1550 with temperature, salinity and depth), for
the two-way travel time that bounds the USBL's fix rate."""


@dataclass(frozen=True)
class SensorConfig:
    """Sensor models and navigation (section ``[sensors]``); `noise` scales every model.

    The numbers are the realistic values at noise = 1 (module docstring: sources); with the
    default noise = 0 all are off and sensing is exact."""

    noise: float = 0.0
    """Noise level [-]: 0 exact (default), 1 realistic, 2 twice the realistic numbers."""
    attitude_sigma_deg: float = 0.2
    """AHRS roll and pitch white noise [deg], 1 sigma."""
    heading_sigma_deg: float = 0.5
    """AHRS heading white noise [deg], 1 sigma."""
    attitude_bias_deg: float = 0.1
    """AHRS roll and pitch turn-on bias [deg], 1 sigma, drawn per episode."""
    heading_bias_deg: float = 1.0
    """AHRS heading turn-on bias [deg], 1 sigma, drawn per episode."""
    attitude_bias_walk_deg: float = 0.005
    """Roll and pitch bias random walk [deg/sqrt(s)]."""
    heading_bias_walk_deg: float = 0.02
    """Heading bias random walk [deg/sqrt(s)]."""
    rate_sigma_deg_s: float = 0.05
    """Gyro white noise [deg/s], 1 sigma."""
    rate_bias_deg_s: float = 0.05
    """Gyro turn-on bias [deg/s], 1 sigma, drawn per episode."""
    rate_bias_walk_deg_s: float = 0.002
    """Gyro bias random walk [deg/s/sqrt(s)]."""
    dvl_sigma_frac: float = 0.002
    """DVL bottom-track noise, proportional part [-] of the speed over ground."""
    dvl_sigma_m_s: float = 0.001
    """DVL bottom-track noise, constant part [m/s]."""
    dvl_water_sigma_frac: float = 0.005
    """DVL water-track noise, proportional part [-] of the speed through the water."""
    dvl_water_sigma_m_s: float = 0.005
    """DVL water-track noise, constant part [m/s]."""
    dvl_dropout: float = 0.01
    """Probability [-] that a step's DVL ping is lost (the last reading is held)."""
    depth_sigma_m: float = 0.05
    """Pressure-depth white noise [m], 1 sigma."""
    fix_period_s: float = 5.0
    """Time between USBL position fixes [s] at noise <= 1; at noise k > 1 it is k times
    longer. Never shorter, per fix, than the two-way acoustic travel time 2 rho / c."""
    fix_sigma_m: float = 0.3
    """USBL fix noise floor sigma_min [m], 1 sigma per horizontal axis (and the range-wise
    sigma with `fix_bearing_split`)."""
    fix_range_frac: float = 0.01
    """USBL fix noise growth k_range [-]: sigma = max(sigma_min, k_range rho) per horizontal
    axis, rho the slant range to the transducer (0: a constant sigma_min at every range)."""
    fix_dropout: float = 0.1
    """Probability [-] that a fix is lost (no reply decoded: multipath, a busy channel)."""
    fix_bearing_split: bool = False
    """Split the fix error into range-wise sigma_min and bearing-wise max(sigma_min, k_range
    rho) (the bearing error dominates far away) instead of the same sigma on both axes."""
    usbl_position: tuple[float, ...] = ()
    """NED position [m] of the USBL transducer, [x, y, z]; empty (default): at the surface
    z = 0 (the scenarios' depth reference) straight above the path's start."""
    current_process_sigma: float = 0.02
    """Current estimator's random-walk process noise [m/s/sqrt(s)] (a filter tuning, not
    scaled by `noise`)."""
    current_prior_sigma: float = 0.5
    """Current estimator's prior uncertainty [m/s] about v_c^n = 0 (not scaled)."""
    sonar_sigma_m: float = 0.05
    """Sonar range noise, constant part [m], 1 sigma (on rays that hit)."""
    sonar_sigma_frac: float = 0.01
    """Sonar range noise, proportional part [-] of the range."""
    sonar_dropout: float = 0.02
    """Probability [-] that a ray misses its return (reads the maximum range)."""
    sonar_clutter: float = 0.005
    """Probability [-] that a ray reads a spurious return at a uniform random range."""
    sonar_latency: bool = False
    """Observe the previous scan instead of the latest (one scan of latency), at any noise."""
    sonar_persistence_m: float = 0.0
    """The vehicle's sonar processing (v1 option; 0: off): a ray's reading counts when it
    agrees within this distance [m] with the same ray's reading in one of the two scans
    before, else the ray holds its last reading if the two before agree, else reads nothing
    (`sonar_noise.persistent_scan`). At any noise: it is processing, not a sensor model."""
    sonar_floor_m: float = 0.0
    """The vehicle's seabed removal (v1 option; 0: off): a ray pointing down whose reading
    lies no nearer than this margin [m] short of where a flat floor at the altimeter's
    altitude would put it reads nothing (`sonar_noise.floor_filter`); returns from what
    rises from the floor stay. Turns the altimeter on (`auv3d.sensors.altimeter`). At any
    noise: processing, not a sensor model."""
    sonar_floor_clear_m: float = 0.0
    """With seabed removal on: a return whose point lies less than this depth [m] below the
    vehicle always stays, however well it fits the flat floor. The altimeter reads the
    ground below the vehicle, so on a rising flank the flat floor rises with it and the slope
    ahead fits it; what reaches up towards the vehicle's own depth is in its way."""
    sonar_floor_slope_deg: float = 0.0
    """With seabed removal on: the floor is a plane through the altimeter's point, tilted
    by the least-squares slope of the scan's downward returns up to this angle [deg], instead
    of flat (0). A floor rising ahead reads nearer than a flat one, fails the flat floor's
    check and stays whole in the image (`sonar_noise.floor_filter`)."""

    def __post_init__(self) -> None:
        pos = self.usbl_position
        if not (
            isinstance(pos, tuple)
            and len(pos) in (0, 3)
            and all(
                isinstance(v, (int, float))
                and not isinstance(v, bool)
                and math.isfinite(v)
                and abs(v) <= MAX_EXTENT_M
                for v in pos
            )
        ):
            raise ValueError(f"sensors.usbl_position must be [] or [x, y, z] with finite "
                             f"|values| <= {MAX_EXTENT_M:g} m, got {pos!r}")  # fmt: skip
        for name, value in self.__dict__.items():
            if name == "usbl_position":
                continue
            if name in BOOL_FIELDS:
                if not isinstance(value, bool):
                    raise ValueError(f"sensors.{name} must be true or false, got {value!r}")
                continue
            if isinstance(value, bool) or not (
                isinstance(value, (int, float)) and math.isfinite(value) and value >= 0
            ):
                raise ValueError(f"sensors.{name} must be a finite number >= 0, got {value!r}")
        if self.noise > MAX_NOISE:
            raise ValueError(f"sensors.noise must be in [0, {MAX_NOISE:g}] (0 exact, 1 realistic), "
                             f"got {self.noise!r}")  # fmt: skip
        for name, value in self.__dict__.items():  # each model's number, before `noise` scales it
            if name in ("noise", "fix_period_s", "usbl_position") or name in BOOL_FIELDS:
                continue
            if value > MAX_MODEL_VALUE:
                raise ValueError(f"sensors.{name} must be <= {MAX_MODEL_VALUE:g}, got {value!r}")
        if self.fix_period_s > 1e6:
            raise ValueError(f"sensors.fix_period_s must be <= 1e6 s, got {self.fix_period_s!r}")
        for name in ("dvl_dropout", "fix_dropout", "sonar_dropout", "sonar_clutter"):
            if getattr(self, name) > 1.0:
                raise ValueError(f"sensors.{name} is a probability in [0, 1], got "
                                 f"{getattr(self, name)!r}")  # fmt: skip
        if self.sonar_floor_slope_deg >= 60.0:
            raise ValueError(f"sensors.sonar_floor_slope_deg must be < 60 deg, got "
                             f"{self.sonar_floor_slope_deg!r}")  # fmt: skip
        if self.fix_period_s <= 0:
            raise ValueError(f"sensors.fix_period_s must be > 0 s, got {self.fix_period_s!r}")

    @property
    def navigation_on(self) -> bool:
        """Whether the navigation models (AHRS, DVL, depth, fixes, estimator) run."""
        return self.noise > 0

    @property
    def sonar_noise_on(self) -> bool:
        """Whether the sonar image is corrupted (range noise, dropouts, clutter)."""
        s = self
        return self.noise > 0 and (s.sonar_sigma_m + s.sonar_sigma_frac + s.sonar_dropout
                                   + s.sonar_clutter) > 0  # fmt: skip

    @property
    def exact(self) -> bool:
        """True: the observation is the truth (no model on, no latency)."""
        return not (
            self.navigation_on
            or self.sonar_noise_on
            or self.sonar_latency
            or self.sonar_persistence_m > 0
            or self.sonar_floor_m > 0
        )

    def consts(self, h: float) -> NavConsts:
        """The compiled step's scalars at this noise level, for step h [s]."""
        k = self.noise
        p_drop = min(k * self.sonar_dropout, 1.0)
        return NavConsts(
            enabled=not self.exact,
            nav_on=self.navigation_on,
            sonar_on=self.sonar_noise_on,
            latency=self.sonar_latency,
            persistence=self.sonar_persistence_m,
            floor=self.sonar_floor_m,
            floor_clear=self.sonar_floor_clear_m,
            floor_slope=math.tan(math.radians(self.sonar_floor_slope_deg)),
            h=float(h),
            dvl_frac=k * self.dvl_sigma_frac,
            dvl_floor=k * self.dvl_sigma_m_s,
            dvlw_frac=k * self.dvl_water_sigma_frac,
            dvlw_floor=k * self.dvl_water_sigma_m_s,
            p_dvl_drop=min(k * self.dvl_dropout, 1.0),
            depth_sigma=k * self.depth_sigma_m,
            fix_steps=max(1, round(self.fix_period_s * max(1.0, k) / h)),
            fix_min=k * self.fix_sigma_m,
            fix_frac=k * self.fix_range_frac,
            fix_split=self.fix_bearing_split,
            p_fix_drop=min(k * self.fix_dropout, 1.0),
            current_q=self.current_process_sigma,
            current_p0=self.current_prior_sigma**2,
            sonar_s0=k * self.sonar_sigma_m,
            sonar_frac=k * self.sonar_sigma_frac,
            p_drop=p_drop,
            p_clutter=min(k * self.sonar_clutter, 1.0 - p_drop),
        )

    def transducer(self, start) -> tuple[float, float, float]:
        """NED position [m] of the USBL transducer for a path starting at `start` (x, y, z):
        `usbl_position`, or at the surface (z = 0) above the start."""
        if self.usbl_position:
            return tuple(float(v) for v in self.usbl_position)
        return float(start[0]), float(start[1]), 0.0

    def sigma_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(white, turn-on bias, bias walk) of [phi, theta, psi, p, q, r] at this noise level,
        in rad, rad/s and per sqrt(s)."""
        k = self.noise * DEG
        a, hd, r = self.attitude_sigma_deg, self.heading_sigma_deg, self.rate_sigma_deg_s
        white = k * np.array([a, a, hd, r, r, r])
        a, hd, r = self.attitude_bias_deg, self.heading_bias_deg, self.rate_bias_deg_s
        bias0 = k * np.array([a, a, hd, r, r, r])
        a, hd = self.attitude_bias_walk_deg, self.heading_bias_walk_deg
        r = self.rate_bias_walk_deg_s
        walk = k * np.array([a, a, hd, r, r, r])
        return white, bias0, walk


STRESS_FIX = {"fix_period_s": 30.0, "fix_sigma_m": 1.0, "fix_range_frac": 0.0,
              "fix_dropout": 0.0}  # fmt: skip
"""The sparse-fix stress setting (with noise = 1): one fix every 30 s, 1 m per axis at every
range, none lost (the realistic setting before the USBL model followed the geometry)."""
PROCESSING_FIELDS = ("sonar_persistence_m", "sonar_floor_m", "sonar_floor_clear_m",
                     "sonar_floor_slope_deg")  # fmt: skip
"""`SensorConfig` fields that are the vehicle's own processing of its readings, not sensor
models: a policy trained with them keeps them at every sensor setting."""

SETTINGS = {"0": {"noise": 0.0}, "1": {"noise": 1.0}, "2": {"noise": 2.0},
            "stress30": {"noise": 1.0, **STRESS_FIX}}  # fmt: skip
"""The named sensor settings of the robustness study: 0 exact, 1 realistic, 2 every sigma and
the fix period doubled, stress30 (`STRESS_FIX`)."""


def recorded_sensors(table: dict) -> dict:
    """A `[sensors]` table as recorded by a policy or run (every field of its time): one
    recorded before the USBL model (no ``fix_range_frac``) meant fixes of a constant sigma
    `fix_sigma_m`, none lost, so the fields added since are filled with the values that keep
    that model, not the defaults. A partial table (a user's changes) is left as it is."""
    if table and "current_prior_sigma" in table and "fix_range_frac" not in table:
        return {"fix_range_frac": 0.0, "fix_dropout": 0.0, **table}
    return table


def sensor_setting(name: str) -> SensorConfig:
    """The `SensorConfig` of a named setting (`SETTINGS`); an unknown name is a ValueError."""
    if name not in SETTINGS:
        raise ValueError(f"unknown sensor setting {name!r}; choose from {', '.join(SETTINGS)}")
    return SensorConfig(**SETTINGS[name])


class NavConsts(NamedTuple):
    """Scalars of the sensor models and the estimator (`SensorConfig.consts`)."""

    enabled: bool  # anything but exact sensing
    nav_on: bool  # AHRS, DVL, depth, fixes and the estimator
    sonar_on: bool  # sonar range noise, dropout, clutter
    latency: bool  # one scan of sonar latency
    persistence: float  # sonar persistence tolerance [m] (0: off)
    floor: float  # sonar seabed-removal margin [m] (0: off)
    floor_clear: float  # ...and the depth below the vehicle [m] above which returns stay
    floor_slope: float  # ...and the largest slope of the fitted floor, tan [-] (0: flat)
    h: float  # step [s]
    dvl_frac: float  # bottom-track sigma = frac |v| + floor [m/s]
    dvl_floor: float
    dvlw_frac: float  # water-track sigma = frac |v_r| + floor [m/s]
    dvlw_floor: float
    p_dvl_drop: float  # probability a ping is lost
    depth_sigma: float  # [m]
    fix_steps: int  # steps between USBL fixes (at least; and never faster than 2 rho / c)
    fix_min: float  # fix sigma floor [m]: sigma = max(fix_min, fix_frac rho)
    fix_frac: float  # fix sigma growth with the slant range rho [-]
    fix_split: bool  # range-wise fix_min, bearing-wise max(fix_min, fix_frac rho)
    p_fix_drop: float  # probability a fix is lost
    current_q: float  # current random-walk sigma [m/s/sqrt(s)]
    current_p0: float  # prior variance of the current [m^2/s^2]
    sonar_s0: float  # range sigma = s0 + frac d [m]
    sonar_frac: float
    p_drop: float  # missed-return probability per ray
    p_clutter: float  # spurious-return probability per ray


class NavArrays(NamedTuple):
    """Per-env sensor noise draws, sensor memories and the estimator state."""

    keys: np.ndarray  # (N, 2) uint64: the episode's stream keys, navigation and sonar
    white: np.ndarray  # (6,) AHRS white-noise sigmas [rad, rad/s]
    bias0: np.ndarray  # (6,) turn-on bias sigmas
    walk: np.ndarray  # (6,) bias random-walk sigmas [per sqrt(s)]
    bias: np.ndarray  # (N, 6) AHRS biases of the episode, [phi, theta, psi, p, q, r]
    dvl: np.ndarray  # (N, 6) last DVL reading: bottom track v_g^b, water track v_r (body)
    dvl_ok: np.ndarray  # (N,) bool: the last ping was received
    p_est: np.ndarray  # (N, 3) estimated NED position [m]
    P_nav: np.ndarray  # (N, 3, 3) covariance of the errors of [p_N, p_E, heading bias]
    psi_bias: np.ndarray  # (N,) estimated AHRS heading bias [rad]
    v_est: np.ndarray  # (N, 3) estimated NED ground velocity [m/s]
    c_est: np.ndarray  # (N, 3) estimated NED current [m/s]
    P_c: np.ndarray  # (N,) variance of the current estimate per axis [m^2/s^2]
    usbl: np.ndarray  # (N, 3) NED position of the USBL transducer [m]
    fix_age: np.ndarray  # (N,) int: steps since the last fix was asked for
    fix_count: np.ndarray  # (N,) int: fixes received in the episode (the reset's included)
    track: np.ndarray  # (N, 10) guidance from the estimate (columns guidance.TRACK_FIELDS)
    dist_meas: np.ndarray  # (N, R, C) the measured (noisy) sonar image [m]
    pooled_next: np.ndarray  # (N, R', C') the pooled closeness of the last scan (latency)
    dist_hist: np.ndarray  # (N, 2, R, C) the two measured images before this one

    @staticmethod
    def empty(num: int, nc: NavConsts, sensors: SensorConfig, shape: tuple[int, int],
              pooled_shape: tuple[int, int]):  # fmt: skip
        """Buffers for `num` envs, sonar images of `shape` pooled to `pooled_shape`; image
        buffers only as large as the models on need."""
        filtering = nc.persistence > 0
        R, C = shape if (nc.sonar_on or filtering or nc.floor > 0) else (1, 1)
        Rh, Ch = shape if filtering else (1, 1)
        Pr, Pc = pooled_shape if nc.latency else (1, 1)
        white, bias0, walk = sensors.sigma_arrays()
        return NavArrays(
            keys=np.zeros((num, 2), dtype=np.uint64),
            white=white, bias0=bias0, walk=walk, bias=np.zeros((num, 6)),
            dvl=np.zeros((num, 6)), dvl_ok=np.ones(num, dtype=np.bool_),
            p_est=np.zeros((num, 3)), P_nav=np.zeros((num, 3, 3)), psi_bias=np.zeros(num),
            v_est=np.zeros((num, 3)),
            c_est=np.zeros((num, 3)), P_c=np.zeros(num), usbl=np.zeros((num, 3)),
            fix_age=np.zeros(num, dtype=np.int64), fix_count=np.zeros(num, dtype=np.int64),
            track=np.zeros((num, 10)),
            dist_meas=np.zeros((num, R, C)), pooled_next=np.zeros((num, Pr, Pc)),
            dist_hist=np.zeros((num, 2, Rh, Ch)),
        )  # fmt: skip


@njit(cache=True)
def measure_state(n, x, v_c_n, meas):
    """Measured state of vehicle n into meas[n] (15,): exact sensing, the truth x[n] (12,) and
    the NED current v_c_n[n] (3,)."""
    for j in range(12):
        meas[n, j] = x[n, j]
    for j in range(3):
        meas[n, 12 + j] = v_c_n[n, j]


@njit(cache=True)
def nav_reset(n, x, nv, nc):
    """Start vehicle n's estimator at a reset: turn-on AHRS biases, a position fix (never
    lost: the vehicle is launched where it is known to be), the current prior (zero,
    variance current_p0). The transducer nv.usbl[n] must be set before."""
    key = nv.keys[n, 0]  # the reset's draws: step 0
    for a in range(6):
        nv.bias[n, a] = nv.bias0[a] * normal(key, BIAS + a)
    z_N, z_E, r00, r01, r11 = usbl_fix(x[n, 0], x[n, 1], x[n, 2], x[n, 2], nv.usbl[n],
                                       normal(key, FIX), normal(key, FIX + 1), nc)  # fmt: skip
    nv.p_est[n, 0] = z_N
    nv.p_est[n, 1] = z_E
    nv.p_est[n, 2] = x[n, 2]
    P = nv.P_nav[n]
    P[:, :] = 0.0
    P[0, 0], P[0, 1], P[1, 0], P[1, 1] = r00, r01, r01, r11
    P[2, 2] = nv.bias0[2] * nv.bias0[2]  # the heading bias: its turn-on spread
    nv.fix_age[n] = 0
    nv.fix_count[n] = 1
    nv.psi_bias[n] = 0.0
    for a in range(3):
        nv.c_est[n, a] = 0.0
    nv.P_c[n] = nc.current_p0
    nv.dvl_ok[n] = True


@njit(cache=True, inline="always")
def _fix_sigmas(dN, dE, dD, nc):
    """(sigma_r, sigma_t, u_N, u_E) of a USBL fix whose vehicle lies (dN, dE, dD) [m] from the
    transducer: the 1-sigma errors along and across the horizontal bearing unit vector u.
    Isotropic: both max(fix_min, fix_frac rho), rho the slant range; with `fix_split`, the
    range-wise error is fix_min (USBL ranges are accurate; the angle is not)."""
    rho = math.sqrt(dN * dN + dE * dE + dD * dD)
    s_t = max(nc.fix_min, nc.fix_frac * rho)
    s_r = nc.fix_min if nc.fix_split else s_t
    dh = math.hypot(dN, dE)
    if dh > 1e-9:
        return s_r, s_t, dN / dh, dE / dh
    return s_r, s_t, 1.0, 0.0  # straight below the transducer: any bearing


@njit(cache=True)
def usbl_fix(x_N, x_E, x_D, z_D, usbl, w0, w1, nc):
    """A USBL fix of a vehicle at the true NED position (x_N, x_E, x_D): the measured
    horizontal position (z_N, z_E), with errors sigma_r w0 along and sigma_t w1 across the
    bearing (`_fix_sigmas` at the true slant range), and the covariance (r00, r01, r11) the
    receiver reports with it: the same model at the slant range of the fix itself (z_D the
    measured depth), which is all a real receiver knows."""
    s_r, s_t, uN, uE = _fix_sigmas(x_N - usbl[0], x_E - usbl[1], x_D - usbl[2], nc)
    z_N = x_N + s_r * w0 * uN - s_t * w1 * uE
    z_E = x_E + s_r * w0 * uE + s_t * w1 * uN
    s_r, s_t, uN, uE = _fix_sigmas(z_N - usbl[0], z_E - usbl[1], z_D - usbl[2], nc)
    a, b = s_r * s_r, s_t * s_t  # R = a u u^T + b t t^T, t = (-u_E, u_N)
    return z_N, z_E, a * uN * uN + b * uE * uE, (a - b) * uN * uE, a * uE * uE + b * uN * uN


@njit(cache=True)
def _nav_predict(P, h, v_N, v_E, q_pos, q_psi):
    """Covariance prediction P <- F P F^T + Q of the horizontal navigation errors
    e = [p_N, p_E, b_psi] (position and heading bias) over one step of h [s].

    With the heading psi_m - b_psi_hat, a bias error e_b turns the dead-reckoned ground
    velocity (v_N, v_E) by -e_b: d(e_p)/dt = (v_E, -v_N) e_b, so F = I + h [[0, 0, v_E],
    [0, 0, -v_N], [0, 0, 0]]. Q: q_pos on each position (white velocity noise over the step),
    q_psi on the bias (its random walk)."""
    a0, a1 = h * v_E, -h * v_N
    P00, P01, P02 = P[0, 0], P[0, 1], P[0, 2]
    P11, P12, P22 = P[1, 1], P[1, 2], P[2, 2]
    n00 = P00 + 2.0 * a0 * P02 + a0 * a0 * P22 + q_pos
    n01 = P01 + a0 * P12 + a1 * P02 + a0 * a1 * P22
    n11 = P11 + 2.0 * a1 * P12 + a1 * a1 * P22 + q_pos
    n02 = P02 + a0 * P22
    n12 = P12 + a1 * P22
    P[0, 0], P[0, 1], P[1, 0], P[1, 1] = n00, n01, n01, n11
    P[0, 2], P[2, 0], P[1, 2], P[2, 1] = n02, n02, n12, n12
    P[2, 2] = P22 + q_psi


@njit(cache=True)
def _fix_update(P, p, psi_bias, n, z_N, z_E, r00, r01, r11):
    """Kalman update of vehicle n's [p_N, p_E, heading bias] estimate with a position fix
    (z_N, z_E) of covariance [[r00, r01], [r01, r11]] [m^2]: H = [I_2 0]."""
    S00, S01, S11 = P[0, 0] + r00, P[0, 1] + r01, P[1, 1] + r11
    det = S00 * S11 - S01 * S01
    if det <= 0.0:
        return
    i00, i01, i11 = S11 / det, -S01 / det, S00 / det  # S^-1
    y0, y1 = z_N - p[0], z_E - p[1]
    # K = P H^T S^-1 (3 x 2), then P <- (I - K H) P, element by element (no allocation)
    k00, k01 = P[0, 0] * i00 + P[0, 1] * i01, P[0, 0] * i01 + P[0, 1] * i11
    k10, k11 = P[1, 0] * i00 + P[1, 1] * i01, P[1, 0] * i01 + P[1, 1] * i11
    k20, k21 = P[2, 0] * i00 + P[2, 1] * i01, P[2, 0] * i01 + P[2, 1] * i11
    p[0] += k00 * y0 + k01 * y1
    p[1] += k10 * y0 + k11 * y1
    psi_bias[n] += k20 * y0 + k21 * y1
    a0, a1, a2 = P[0, 0], P[0, 1], P[0, 2]  # the rows of H P before the update
    b0, b1, b2 = P[1, 0], P[1, 1], P[1, 2]
    c2 = P[2, 2]
    P[0, 0] = a0 - k00 * a0 - k01 * b0
    P[0, 1] = P[1, 0] = a1 - k00 * a1 - k01 * b1
    P[0, 2] = P[2, 0] = a2 - k00 * a2 - k01 * b2
    P[1, 1] = b1 - k10 * a1 - k11 * b1
    P[1, 2] = P[2, 1] = b2 - k10 * a2 - k11 * b2
    P[2, 2] = c2 - k20 * a2 - k21 * b2


@njit(cache=True, inline="always")
def _wrap(angle):
    """`ssa(angle)`, skipped for an angle already in [-pi, pi) (nearly every reading: the
    truth plus a small error), which saves the floating-point remainder."""
    return angle if -math.pi <= angle < math.pi else ssa(angle)


@njit(cache=True)
def navigate(n, step, x, v_n, nv, nc, meas):
    """One step of vehicle n's sensors and estimator (module docstring), writing the measured
    row meas[n] and the estimated NED position and ground velocity nv.p_est[n], nv.v_est[n].

    x (N, 12) true state, v_n (N, 3) true NED ground velocity; step: the episode's step count
    (0 at a reset: readings only, no integration, no fix, no current update). The compiled env
    step calls `navigate_arrays` with the arrays of `nv` bound once outside its loop."""
    navigate_arrays(n, step, x, v_n, nv.keys, nv.bias, nv.walk, nv.white, nv.dvl,
                    nv.dvl_ok, nv.psi_bias, nv.p_est, nv.v_est, nv.P_nav, nv.P_c, nv.c_est,
                    nv.usbl, nv.fix_age, nv.fix_count, nc, meas)  # fmt: skip


@njit(cache=True, inline="always")
def navigate_arrays(n, step, x, v_n, keys, bias, walk, white, dvl, dvl_ok, psi_bias, p_est,
                    v_est, P_nav, P_c, c_est, usbl, fix_age, fix_count, nc, meas):  # fmt: skip
    """`navigate` on the arrays of `NavArrays` (same names). Inlined, with arrays the caller
    bound before its loop: each field of a struct read inside the env step's loop costs an
    atomic reference count up and down per read (docs/architecture.md); measured 745 ns a
    vehicle-step through the struct, 512 ns like this."""
    h = nc.h
    key = keys[n, 0]
    k0 = step * NAV_DRAWS  # this step's draws: normal(key, k0 + column), uniform(...)
    b = bias[n]
    if step > 0:  # AHRS biases drift (random walk)
        sh = math.sqrt(h)
        for a in range(6):
            b[a] += walk[a] * sh * normal(key, k0 + BIAS + a)
    phi = _wrap(x[n, 3] + b[0] + white[0] * normal(key, k0 + ATT))
    theta = _wrap(x[n, 4] + b[1] + white[1] * normal(key, k0 + ATT + 1))
    psi_m = x[n, 5] + b[2] + white[2] * normal(key, k0 + ATT + 2)  # AHRS heading (unwrapped)
    # DVL: bottom track v_g^b = R^T v_n and water track nu_r (linear part), one ping a step
    d = dvl[n]
    ok = step == 0 or uniform(key, k0 + DVL_LOST) >= nc.p_dvl_drop  # the reset's is received
    cphi, sphi = math.cos(x[n, 3]), math.sin(x[n, 3])  # the true attitude's
    cth, sth = math.cos(x[n, 4]), math.sin(x[n, 4])
    cpsi, spsi = math.cos(x[n, 5]), math.sin(x[n, 5])
    if ok:
        R00, R01, R02, R10, R11, R12, R20, R21, R22 = rzyx_sincos(cphi, sphi, cth, sth, cpsi,
                                                                  spsi)  # fmt: skip
        vx, vy, vz = v_n[n, 0], v_n[n, 1], v_n[n, 2]
        g0 = R00 * vx + R10 * vy + R20 * vz
        g1 = R01 * vx + R11 * vy + R21 * vz
        g2 = R02 * vx + R12 * vy + R22 * vz
        sg = nc.dvl_frac * math.sqrt(g0 * g0 + g1 * g1 + g2 * g2) + nc.dvl_floor
        u, v, ww = x[n, 6], x[n, 7], x[n, 8]
        sw = nc.dvlw_frac * math.sqrt(u * u + v * v + ww * ww) + nc.dvlw_floor
        d[0] = g0 + sg * normal(key, k0 + DVL_G)
        d[1] = g1 + sg * normal(key, k0 + DVL_G + 1)
        d[2] = g2 + sg * normal(key, k0 + DVL_G + 2)
        d[3] = u + sw * normal(key, k0 + DVL_W)
        d[4] = v + sw * normal(key, k0 + DVL_W + 1)
        d[5] = ww + sw * normal(key, k0 + DVL_W + 2)
    else:
        sg = nc.dvl_floor
        sw = nc.dvlw_floor
    dvl_ok[n] = ok
    # The heading corrected by the filter's estimate of the AHRS heading bias
    psi = _wrap(psi_m - psi_bias[n])
    # Estimated NED ground velocity from the (held) bottom track and the estimated attitude,
    # its sines and cosines from the truth's (the readings lie within a degree or so of it)
    sphi, cphi = sin_cos_near(phi, x[n, 3], sphi, cphi)
    sth, cth = sin_cos_near(theta, x[n, 4], sth, cth)
    spsi, cpsi = sin_cos_near(psi, x[n, 5], spsi, cpsi)
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = rzyx_sincos(cphi, sphi, cth, sth, cpsi, spsi)
    ve0 = R00 * d[0] + R01 * d[1] + R02 * d[2]
    ve1 = R10 * d[0] + R11 * d[1] + R12 * d[2]
    ve2 = R20 * d[0] + R21 * d[1] + R22 * d[2]
    p = p_est[n]
    ve = v_est[n]
    depth = x[n, 2] + nc.depth_sigma * normal(key, k0 + DEPTH)  # the pressure sensor
    if step > 0:
        # Dead reckoning (trapezoid); the error covariance of [p_N, p_E, heading bias]
        p[0] += 0.5 * h * (ve[0] + ve0)
        p[1] += 0.5 * h * (ve[1] + ve1)
        q_pos = h * h * (sg * sg + (ve0 * ve0 + ve1 * ve1) * white[2] ** 2)  # DVL, heading
        _nav_predict(P_nav[n], h, ve0, ve1, q_pos, walk[2] ** 2 * h)
        # USBL: a fix is asked for every fix_steps, but no sooner than the reply to the last
        # one can come back (two-way travel time 2 rho / c); a reply can be lost.
        fix_age[n] += 1
        if fix_age[n] >= nc.fix_steps:
            u0, u1, u2 = usbl[n, 0], usbl[n, 1], usbl[n, 2]
            rho = math.sqrt((x[n, 0] - u0) ** 2 + (x[n, 1] - u1) ** 2 + (x[n, 2] - u2) ** 2)
            if fix_age[n] * h >= 2.0 * rho / SOUND_SPEED:
                fix_age[n] = 0
                if uniform(key, k0 + FIX_LOST) >= nc.p_fix_drop:
                    w0, w1 = normal(key, k0 + FIX), normal(key, k0 + FIX + 1)
                    z_N, z_E, r00, r01, r11 = usbl_fix(x[n, 0], x[n, 1], x[n, 2], depth, usbl[n],
                                                       w0, w1, nc)  # fmt: skip
                    _fix_update(P_nav[n], p, psi_bias, n, z_N, z_E, r00, r01, r11)
                    fix_count[n] += 1
        # Current: random-walk prediction, then the DVL's two modes as its measurement
        P_c[n] += nc.current_q * nc.current_q * h
        if ok:
            dx, dy, dz = d[0] - d[3], d[1] - d[4], d[2] - d[5]
            z0 = R00 * dx + R01 * dy + R02 * dz
            z1 = R10 * dx + R11 * dy + R12 * dz
            z2 = R20 * dx + R21 * dy + R22 * dz
            Rc = sg * sg + sw * sw
            S = P_c[n] + Rc
            K = P_c[n] / S if S > 0.0 else 1.0
            c = c_est[n]
            c[0] += K * (z0 - c[0])
            c[1] += K * (z1 - c[1])
            c[2] += K * (z2 - c[2])
            P_c[n] *= 1.0 - K
    p[2] = depth
    ve[0], ve[1], ve[2] = ve0, ve1, ve2
    m = meas[n]
    m[0], m[1], m[2] = p[0], p[1], p[2]
    m[3], m[4], m[5] = phi, theta, psi
    m[6], m[7], m[8] = d[3], d[4], d[5]
    for a in range(3):
        m[9 + a] = x[n, 9 + a] + b[3 + a] + white[3 + a] * normal(key, k0 + RATE + a)
        m[12 + a] = c_est[n, a]
