"""auv3d: 6-DOF AUV simulation and deep-RL control for 3D path following and collision avoidance.

Reproduces and extends Havenstrøm, Rasheed & San (2020), "Deep Reinforcement Learning Controller
for 3D Path-following and Collision Avoidance by Autonomous Underwater Vehicles".

``import auv3d`` registers the Gymnasium ids ``auv3d/PathColav3d-v0`` (the paper's task) and
``auv3d/PathColav3d-v1`` (auv3d's formulation); the environment module and
Stable-Baselines3 are imported only when an environment is made.

Comments and docstrings cite "model §N": section N of ``docs/model.md``, the model described
in the project's own words (its sections are numbered like the task's specification).
"""

from auv3d.common.numba_cache import ensure_cache_dir

ensure_cache_dir()  # before any compiled function is defined (a read-only install, issue 21)

from auv3d.control.autopilot import AutopilotGains, LOSAutopilot  # noqa: E402
from auv3d.envs import ENV_ID, ENV_IDS, make, make_vec  # noqa: E402
from auv3d.envs.config import EnvConfig  # noqa: E402
from auv3d.policies.policy import Policy, load_policy  # noqa: E402
from auv3d.sim.simulator import Simulator  # noqa: E402
from auv3d.vehicle.parameters import VehicleParams  # noqa: E402
from auv3d.world.path import QPMIPath  # noqa: E402

__version__ = "0.1.0"


def _register() -> None:
    try:
        import gymnasium
    except ImportError:  # pragma: no cover - gymnasium is a dependency
        return
    for version, env_id in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point="auv3d.envs.gym_env:PathColav3dEnv",
                               kwargs={"version": version})  # fmt: skip


_register()

__all__ = [
    "ENV_ID",
    "ENV_IDS",
    "AutopilotGains",
    "EnvConfig",
    "LOSAutopilot",
    "QPMIPath",
    "Simulator",
    "VehicleParams",
    "__version__",
    "make",
    "make_vec",
    "load_policy",
    "Policy",
]
