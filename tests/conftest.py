"""Shared fixtures and the hypothesis profile for the vehicle-core tests.

Numba compiles (or loads from its cache) on the first call of a kernel, so hypothesis deadlines
are off; example counts stay modest to keep the suite well under a minute on two cores.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, settings

from auv3d.vehicle.parameters import VehicleParams
from auv3d.world.path import QPMIPath
from auv3d.world.scenarios import TEST_PATH_WAYPOINTS

settings.register_profile(
    "auv3d",
    max_examples=100,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("auv3d")

# A straight path along +x (north): chi_p = 0, upsilon_p = 0 everywhere.
STRAIGHT_X = ((0.0, 0.0, 0.0), (50.0, 0.0, 0.0), (100.0, 0.0, 0.0))

# A hairpin: two straight legs 6 m apart (y = 0 and y = 6 for x in [0, 20]) joined by a turn
# at x ~ 46; parameter u ~ x on the first leg and u ~ 93.4 - x on the way back.
HAIRPIN = ((0, 0, 0), (20, 0, 0), (40, 0, 0), (46, 3, 0), (40, 6, 0), (20, 6, 0), (0, 6, 0))


@pytest.fixture(scope="session")
def neutral() -> VehicleParams:
    """Neutrally buoyant vehicle (W = B): rest is an equilibrium."""
    return VehicleParams(net_buoyancy=0.0)


@pytest.fixture(scope="session")
def test_path() -> QPMIPath:
    return QPMIPath(TEST_PATH_WAYPOINTS)


@pytest.fixture(scope="session")
def straight_path() -> QPMIPath:
    return QPMIPath(STRAIGHT_X)


@pytest.fixture(scope="session")
def hairpin_path() -> QPMIPath:
    return QPMIPath(HAIRPIN)
