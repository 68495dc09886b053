"""Navigation: where the true state becomes what the vehicle believes about itself.

The observation is built from a *measured* state, never from the simulator's truth directly:
`measure_state` fills, per vehicle, the row

    meas[n] = [eta (6), nu_r (6), v_c^n (3)]   (NED position [m], Euler angles [rad],
                                                 velocities relative to the water [m/s],
                                                 rates [rad/s], NED current [m/s])

that `auv3d.envs.observation.observe_one` reads, beside the sonar image that
`auv3d.sensors.sonar` produces. Today's models are exact (the paper's assumption: "all states,
including the ocean current, available for feedback"), so the row is the truth; sensor noise,
drift, dropouts and a state estimator plug in here, behind the same row.
"""

from __future__ import annotations

from numba import njit

__all__ = ["MEASURED_DIM", "MEASURED_NAMES", "measure_state"]

MEASURED_NAMES = ("x_n", "y_n", "z_n", "phi", "theta", "psi", "u_r", "v_r", "w_r", "p", "q",
                  "r", "v_c_north", "v_c_east", "v_c_down")  # fmt: skip
MEASURED_DIM = len(MEASURED_NAMES)


@njit(cache=True)
def measure_state(n, x, v_c_n, meas):
    """Measured state of vehicle n into meas[n] (15,): exact sensing, the truth x[n] (12,) and
    the NED current v_c_n[n] (3,)."""
    for j in range(12):
        meas[n, j] = x[n, j]
    for j in range(3):
        meas[n, 12 + j] = v_c_n[n, j]
