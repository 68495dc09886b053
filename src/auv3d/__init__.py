"""auv3d: 6-DOF AUV simulation and deep-RL control for 3D path following and collision avoidance.

Reproduces and extends Havenstrøm, Rasheed & San (2020), "Deep Reinforcement Learning Controller
for 3D Path-following and Collision Avoidance by Autonomous Underwater Vehicles".
"""

from auv3d.autopilot import AutopilotGains, LOSAutopilot
from auv3d.path import QPMIPath
from auv3d.simulator import Simulator
from auv3d.vehicle import VehicleParams

__version__ = "0.1.0"

__all__ = [
    "AutopilotGains",
    "LOSAutopilot",
    "QPMIPath",
    "Simulator",
    "VehicleParams",
    "__version__",
]
