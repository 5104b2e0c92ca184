"""Scenario configuration of the Gymnasium environments (defaults: the paper's protocol).

Constructor kwargs of the envs (``gym.make(id, **kwargs)``) override these fields, nested ones
as mappings: ``gym.make("shapegrasp_env:ShapeGrasp-Table-v0", observe_s=1.0,
perception={"refine": {"enabled": False}})``. ``fast=True`` switches to ``FAST_OVERRIDES``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from shapegrasp_env.config import (
    NON_NEGATIVE,
    POSITIVE,
    ConfigError,
    Range,
    check_fields,
    from_mapping,
    replace,
)
from shapegrasp_env.perception.config import PerceptionConfig
from shapegrasp_env.sim.generator import CLASSES as GENERATED_CLASSES
from shapegrasp_env.sim.sensor import SensorConfig

SceneKind = Literal["tripod", "table", "clutter"]
Placement = Literal["random", "upright", "lying", "fixed"]


@dataclass(frozen=True)
class ScenarioConfig:
    """Everything an episode depends on besides the seed."""

    scene: SceneKind = "table"
    # Object set: named objects (empty = every named object), or `procedural` generated ones
    # drawn from `procedural_seed`, or every mesh in `objects_dir`. Exactly one source is used:
    # objects_dir, then procedural, then names.
    objects: tuple[str, ...] = ()
    procedural: int = 0
    procedural_seed: int = 0
    # Only the generated objects of these classes (``sim.generator.CLASSES``) among the
    # `procedural` ones; empty: every class. Object i of a seed stays object i.
    procedural_classes: tuple[str, ...] = ()
    objects_dir: str | None = None
    placement: Placement = "random"
    clutter_objects: int = 5  # paper, experiment C
    max_attempts: int = 5  # clutter: grasp decisions before the episode is truncated (paper: 5)
    n_viewpoints: int = 5  # paper, Fig. 7
    slots_per_strategy: int = 3
    observe_s: float = 3.0  # paper: 3 s from each viewpoint
    sensor_hz: float = 10.0  # frames per simulated second while observing
    hold_s: float = 10.0  # paper: the object must stay in the hand 10 s after the lift
    lift_height: float = 0.30  # paper: 30 cm
    render_width: int = 640  # the "rgb_array" scene camera
    render_height: int = 480
    sensor: SensorConfig = field(default_factory=SensorConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)

    def __post_init__(self) -> None:
        check_fields(self, _SCENARIO_RANGES)
        check_generated_classes(self.procedural_classes, "procedural_classes")
        if self.procedural_classes and self.procedural == 0:
            raise ConfigError.at("procedural_classes", "needs procedural > 0 (it selects among "
                                 "the generated objects)")
        if self.frames_per_viewpoint < 1:
            raise ConfigError.at(
                "observe_s", f"{self.observe_s} s at sensor_hz={self.sensor_hz} gives no frame"
            )

    @property
    def frames_per_viewpoint(self) -> int:
        """Depth frames taken during one observation."""
        return int(round(self.observe_s * self.sensor_hz))


def check_generated_classes(classes: tuple[str, ...], key: str) -> None:
    """ConfigError at ``key`` naming the classes that are not the generator's."""
    unknown = sorted(set(classes) - set(GENERATED_CLASSES))
    if unknown:
        raise ConfigError.at(key, f"unknown class(es) {unknown}; the generator's are "
                             f"{', '.join(GENERATED_CLASSES)}")


AT_LEAST_ONE = Range(ge=1)
_SCENARIO_RANGES = {
    "procedural": NON_NEGATIVE,
    "procedural_seed": NON_NEGATIVE,
    "clutter_objects": AT_LEAST_ONE,
    "max_attempts": AT_LEAST_ONE,
    "n_viewpoints": AT_LEAST_ONE,
    "slots_per_strategy": AT_LEAST_ONE,
    "observe_s": POSITIVE,
    "sensor_hz": POSITIVE,
    "hold_s": NON_NEGATIVE,
    "lift_height": POSITIVE,
    "render_width": AT_LEAST_ONE,
    "render_height": AT_LEAST_ONE,
}


# The fast configuration for learning: the same physics, scene and trial (10 s hold included),
# but a 0.6 s observation at 5 Hz (3 frames) instead of 3 s at 10 Hz (30 frames). Tracking
# then filters noise with 3 frames instead of 30, so fewer spurious hypotheses are removed:
# candidate sets are a little noisier than in the paper's protocol.
FAST_OVERRIDES: dict[str, Any] = {
    "observe_s": 0.6,
    "sensor_hz": 5.0,
}


def scenario_config(scene: SceneKind, fast: bool = False, **overrides: Any) -> ScenarioConfig:
    """The config of one env id with kwargs applied (unknown keys rejected, naming them).

    The tripod defaults to upright placements: on its small pad most boxes, mugs and fruit find
    no resting pose in a uniformly random orientation, and an object that cannot be placed is
    an error (never silently another object); ``placement="random"`` still asks for it.
    """
    defaults: dict[str, Any] = {"scene": scene}
    if scene == "tripod":
        defaults["placement"] = "upright"
    config = from_mapping(ScenarioConfig, defaults)
    if fast:
        config = replace(config, FAST_OVERRIDES)
    return replace(config, overrides)
