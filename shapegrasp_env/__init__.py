"""shapegrasp: Eppner & Brock's shape-adaptability-aware grasping, simulated in MuJoCo.

Importing this package is cheap (no MuJoCo model is loaded) and registers the Gymnasium ids
``ShapeGrasp-Tripod-v0``, ``ShapeGrasp-Table-v0`` and ``ShapeGrasp-Clutter-v0``. Subpackages:

- ``shapegrasp_env.sim``: the PUMA 560 + Barrett BH8-262 robot, scenes, sensor, grasp trial.
- ``shapegrasp_env.perception``: the paper's perception (pure numpy/scipy).
- ``shapegrasp_env.envs``: the Gymnasium environments.
"""

from gymnasium.envs.registration import WrapperSpec, register, registry

__version__ = "0.1.0"

ENV_IDS = {
    "ShapeGrasp-Tripod-v0": "shapegrasp_env.envs.shapegrasp:TripodEnv",
    "ShapeGrasp-Table-v0": "shapegrasp_env.envs.shapegrasp:TableEnv",
    "ShapeGrasp-Clutter-v0": "shapegrasp_env.envs.shapegrasp:ClutterEnv",
}

# Gymnasium's passive env checker breaks for good when the first reset() raises; the ids use
# the same checker made robust to that (shapegrasp_env/envs/checker.py) in its place.
_CHECKER = WrapperSpec(
    name="ShapeGraspEnvChecker",
    entry_point="shapegrasp_env.envs.checker:ShapeGraspEnvChecker",
    kwargs={},
)

for _env_id, _entry_point in ENV_IDS.items():
    if _env_id not in registry:
        # Tripod/table end after one grasp or five viewpoints; clutter after five attempts and
        # five viewpoint changes at most, so a step limit only guards against misuse.
        register(
            id=_env_id,
            entry_point=_entry_point,
            max_episode_steps=50,
            disable_env_checker=True,
            additional_wrappers=(_CHECKER,),
        )
