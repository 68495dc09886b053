"""auv3d: 6-DOF AUV simulation and deep-RL control for 3D path following and collision avoidance.

Reproduces and extends Havenstrøm, Rasheed & San (2020), "Deep Reinforcement Learning Controller
for 3D Path-following and Collision Avoidance by Autonomous Underwater Vehicles".

``import auv3d`` registers the Gymnasium ids ``auv3d/PathColav3d-v0`` (the paper's task) and
``auv3d/PathColav3dPlus-v1`` (auv3d's formulation; its old id ``auv3d/PathColav3d-v1`` is a
deprecated alias), each with a vector entry point (``gymnasium.make_vec``); the environment
modules and Stable-Baselines3 are imported only when an environment is made.

Comments and docstrings cite "model §N": section N of ``docs/model.md``, the model described
in the project's own words (its sections are numbered like the task's specification).
"""

from auv3d.common.numba_cache import ensure_cache_dir

ensure_cache_dir()  # before any compiled function is defined (a read-only install, issue 21)

from auv3d.control.autopilot import AutopilotGains, LOSAutopilot  # noqa: E402
from auv3d.envs import ENV_ALIASES, ENV_ID, ENV_IDS, make, make_vec  # noqa: E402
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
                               vector_entry_point="auv3d.envs.vector_env:AUVVectorEnv",
                               kwargs={"version": version})  # fmt: skip
    for old, new in ENV_ALIASES.items():
        if old not in gymnasium.registry:
            version = next(v for v, i in ENV_IDS.items() if i == new)
            gymnasium.register(old, entry_point="auv3d.envs.gym_env:renamed_env",
                               vector_entry_point="auv3d.envs.vector_env:renamed_vector_env",
                               kwargs={"version": version, "renamed_to": new})  # fmt: skip
            # Gymnasium parses the name from the id: as PathColav3d v1 the alias would make
            # PathColav3d-v0 "out of date". It is the new id's name and version under an old
            # spelling (tests/envs/test_vector_env.py checks that neither id warns).
            spec = gymnasium.registry[old]
            spec.namespace, spec.name, spec.version = gymnasium.envs.registration.parse_env_id(new)


_register()

__all__ = [
    "ENV_ALIASES",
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
