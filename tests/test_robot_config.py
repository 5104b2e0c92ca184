"""configs/robot.yaml spells out the defaults; bad keys/values fail with the key path."""

from __future__ import annotations

from pathlib import Path

import pytest

from shapegrasp_env.config import ConfigError, from_mapping
from shapegrasp_env.sim.robot_config import RobotConfig, load_robot_config

YAML = Path(__file__).resolve().parent.parent / "configs" / "robot.yaml"


def test_robot_yaml_equals_the_dataclass_defaults():
    assert load_robot_config(YAML) == RobotConfig()


def test_overrides_and_errors_name_the_key_path():
    cfg = from_mapping(RobotConfig, {"scene": {"hand": {"breakaway_torque": 0.1}}})
    assert cfg.scene.hand.breakaway_torque == 0.1
    assert cfg.trial == RobotConfig().trial
    with pytest.raises(ConfigError, match="scene.hand.breakaway"):
        from_mapping(RobotConfig, {"scene": {"hand": {"breakaway": 0.1}}})
    with pytest.raises(ConfigError, match="trial.hold_s"):
        from_mapping(RobotConfig, {"trial": {"hold_s": "long"}})
