"""shapegrasp: Eppner & Brock's shape-adaptability-aware grasping, simulated in MuJoCo.

Importing this package is cheap: it loads no MuJoCo model. Subpackages:

- ``shapegrasp_env.sim``: the PUMA 560 + Barrett BH8-262 robot, scenes, sensor, grasp trial.
- ``shapegrasp_env.perception``: the paper's perception (pure numpy/scipy).
- ``shapegrasp_env.envs``: the Gymnasium environments.
"""

__version__ = "0.1.0"
