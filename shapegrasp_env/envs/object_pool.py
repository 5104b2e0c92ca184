"""Which objects an episode can use, and where they are put (seeded by the env's RNG)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from shapegrasp_env.envs import clutter_layouts
from shapegrasp_env.envs.config import ScenarioConfig
from shapegrasp_env.sim import placement
from shapegrasp_env.sim.generator import generate_objects, generated_class
from shapegrasp_env.sim.mesh_loader import load_objects_dir
from shapegrasp_env.sim.object_spec import ObjectSpec
from shapegrasp_env.sim.objects import (
    get_object,
    lowest_point,
    named_objects,
    object_points,
    quat_to_mat,
)
from shapegrasp_env.sim.scene import OBJECT_SITE_XY, TABLE_TOP_Z, TRIPOD_TOP_Z, PlacedObject

CLUTTER_RADIUS_M = 0.18  # clutter objects are spread within this half-width of the object site
CLUTTER_GAP_M = 0.01  # at least this much table between two clutter objects' footprints
CLUTTER_PLACEMENT_TRIES = 500  # positions tried per object
CLUTTER_DRAWS = 40  # arrangements of the episode's objects tried per placement (a tight set
# of five boxes fits in ~30 % of them: 40 tries fail once in ~10^6)
REST_GAP_M = 0.001  # objects are put this far above the surface, then settle


@dataclass(frozen=True)
class ObjectPool:
    """The object set of a scenario: named, generated or user meshes."""

    objects: tuple[ObjectSpec, ...]
    source: str

    @classmethod
    def from_config(cls, config: ScenarioConfig) -> ObjectPool:
        if config.objects_dir is not None:
            objs = load_objects_dir(config.objects_dir)
            source = f"dir:{config.objects_dir}"
        elif config.procedural > 0:
            objs = generate_objects(config.procedural, config.procedural_seed)
            source = f"procedural:{config.procedural}@{config.procedural_seed}"
            if config.procedural_classes:
                wanted = set(config.procedural_classes)
                objs = [o for o in objs if generated_class(o) in wanted]
                source += ":" + ",".join(config.procedural_classes)
        elif config.objects:
            objs = [get_object(name) for name in config.objects]
            source = "named:" + ",".join(config.objects)
        else:
            objs = list(named_objects().values())
            source = "named:all"
        if not objs:
            raise ValueError(f"the object set {source!r} is empty")
        return cls(objects=tuple(objs), source=source)

    @property
    def names(self) -> list[str]:
        return [o.name for o in self.objects]

    def by_name(self, name: str) -> ObjectSpec:
        for obj in self.objects:
            if obj.name == name:
                return obj
        raise ValueError(
            f"object {name!r} is not in this env's object set; choose from {self.names}"
        )

    def choose(
        self, kind: str, rng: np.random.Generator, options: dict[str, Any], config: ScenarioConfig
    ) -> list[ObjectSpec]:
        """The episode's objects: those named in ``options["object"]``, else drawn from ``rng``
        (clutter with ``options["layout"]``: the layout's objects, envs/clutter_layouts.py)."""
        if kind == "clutter" and options.get("layout") is not None:
            if options.get("object") is not None:
                raise ValueError("options['layout'] fixes the objects: do not give 'object' too")
            return [self.by_name(n) for n in clutter_layouts.layout_objects(options["layout"])]
        if options.get("layout") is not None:
            raise ValueError(f"options['layout'] is for the clutter scenario, not {kind!r}")
        if kind == "clutter":
            return self._choose_many(rng, options.get("object"), config.clutter_objects)
        name = options.get("object")
        if name is not None and not isinstance(name, str):
            raise ValueError(f"options['object'] must be one object name, got {name!r}")
        return [self.by_name(name) if name else self.objects[int(rng.integers(len(self.objects)))]]

    def place(
        self,
        kind: str,
        rng: np.random.Generator,
        options: dict[str, Any],
        config: ScenarioConfig,
        objects: Sequence[ObjectSpec] | None = None,
    ) -> list[PlacedObject]:
        """Initial poses of ``objects`` (default: ``choose`` them first).

        Only the poses are drawn here, so a caller that places again (a pose that did not come
        to rest) keeps the episode's objects; an arrangement that cannot be found is a
        ValueError naming the object, never another object in its place.
        """
        chosen = self.choose(kind, rng, options, config) if objects is None else list(objects)
        mode = options.get("placement", config.placement)
        if kind == "clutter" and options.get("layout") is not None:
            return clutter_layouts.paper_layout({o.name: o for o in chosen})
        if kind == "clutter":
            # Another arrangement of the same objects when one does not fit around the site.
            for attempt in range(CLUTTER_DRAWS):
                try:
                    return self._spread(chosen, rng, mode)
                except ValueError as exc:
                    if attempt + 1 == CLUTTER_DRAWS:
                        raise ValueError(f"{exc}, in {CLUTTER_DRAWS} arrangements of "
                                         f"{[o.name for o in chosen]}") from None
        obj = chosen[0]
        surface = TRIPOD_TOP_Z if kind == "tripod" else TABLE_TOP_Z
        pos, quat = placement.sample_pose(obj, rng, surface, OBJECT_SITE_XY, mode=mode)
        if "quat" in options:
            quat = _unit_quat(options["quat"])
            pos = np.array([*OBJECT_SITE_XY, surface + REST_GAP_M - lowest_point(obj, quat)])
        return [PlacedObject(obj, tuple(pos), tuple(quat))]

    def _choose_many(
        self, rng: np.random.Generator, names: Sequence[str] | None, count: int
    ) -> list[ObjectSpec]:
        if names:
            if isinstance(names, str):
                names = [names]
            return [self.by_name(n) for n in names]
        with_replacement = count > len(self.objects)
        idx = rng.choice(len(self.objects), size=count, replace=with_replacement)
        return [self.objects[int(i)] for i in idx]

    def _spread(
        self, objs: list[ObjectSpec], rng: np.random.Generator, mode: str
    ) -> list[PlacedObject]:
        """Non-overlapping poses around the object site (rejection sampling on footprints).

        Each try draws an orientation and a position; an object's footprint is the circle
        around its body origin that holds its table-plane projection in that orientation.
        """
        placed: list[PlacedObject] = []
        footprints: list[tuple[np.ndarray, float]] = []
        for i, obj in enumerate(objs):
            points = object_points(obj)
            for _ in range(CLUTTER_PLACEMENT_TRIES):
                xy = np.asarray(OBJECT_SITE_XY) + rng.uniform(
                    -CLUTTER_RADIUS_M, CLUTTER_RADIUS_M, 2
                )
                pos, quat = placement.sample_pose(obj, rng, TABLE_TOP_Z, tuple(xy), mode=mode)
                radius = float(np.linalg.norm((points @ quat_to_mat(quat).T)[:, :2], axis=1).max())
                if all(np.linalg.norm(xy - c) > radius + r + CLUTTER_GAP_M for c, r in footprints):
                    break
            else:
                raise ValueError(
                    f"could not place {len(objs)} objects without overlap within "
                    f"{CLUTTER_RADIUS_M} m of the object site ({obj.name!r} did not fit)"
                )
            footprints.append((xy, radius))
            placed.append(PlacedObject(_renamed(obj, f"{obj.name}_{i}"), tuple(pos), tuple(quat)))
        return placed


def _renamed(obj: ObjectSpec, name: str) -> ObjectSpec:
    return replace(obj, name=name)


def _unit_quat(quat: Any) -> np.ndarray:
    q = np.asarray(quat, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
        raise ValueError(f"options['quat'] must be 4 finite numbers (w, x, y, z), got {quat!r}")
    return q / np.linalg.norm(q)
