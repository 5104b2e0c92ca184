"""One config for the simulated robot: scene physics (with the hand) and the grasp trial.

``configs/robot.yaml`` spells out every default; load it (or a copy with overrides) with
``load_robot_config(path)``. Unknown keys and wrong types fail with the key path named.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from shapegrasp_env.config import from_yaml
from shapegrasp_env.sim.scene import SceneConfig
from shapegrasp_env.sim.trial import TrialConfig


@dataclass(frozen=True)
class RobotConfig:
    """Scene physics (``scene``, incl. ``scene.hand``) and trial protocol (``trial``)."""

    scene: SceneConfig = field(default_factory=SceneConfig)
    trial: TrialConfig = field(default_factory=TrialConfig)


def load_robot_config(path: str | Path) -> RobotConfig:
    """Read a ``RobotConfig`` from YAML (keys left out keep their defaults)."""
    return from_yaml(RobotConfig, path)
