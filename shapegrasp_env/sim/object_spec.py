"""What an object is, independent of where it comes from (named, generated, user mesh).

An ``ObjectSpec`` is a rigid body made of one or more collision geoms (primitives or convex
meshes) with a total mass and a friction coefficient. ``add_object`` attaches it to a
``mujoco.MjSpec`` as a free body, which is how every scene gets its objects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

GEOM_KINDS = ("sphere", "cylinder", "box", "capsule", "ellipsoid", "mesh")

# Object contacts with the table and with each other use condim 6, so rolling resistance acts:
# without it a round object set down slightly off its rest pose rolls on for seconds. The
# rolling coefficient is a length (m): resisting torque = ROLLING_FRICTION_M * normal force,
# ~1 mm for fruit/balls on wood (order of magnitude of rolling-resistance lengths for soft
# objects). Hand-object contacts are explicit pairs with their own settings (sim/scene.py).
TORSIONAL_FRICTION_M = 0.005
ROLLING_FRICTION_M = 0.001
OBJECT_CONDIM = 6

_MJ_GEOM = {
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}


@dataclass(frozen=True)
class GeomSpec:
    """One collision geom of an object, in the object's body frame.

    ``size`` follows MuJoCo's conventions (sphere: (r,), cylinder/capsule: (r, half_height),
    box/ellipsoid: half extents). A mesh geom carries ``vertices`` (N, 3) in metres and,
    optionally, ``faces`` (M, 3); MuJoCo collides with the mesh's convex hull.
    """

    kind: str
    size: tuple[float, ...] = ()
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    vertices: np.ndarray | None = field(default=None, compare=False, repr=False)
    faces: np.ndarray | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.kind not in GEOM_KINDS:
            raise ValueError(f"geom kind {self.kind!r} is not one of {GEOM_KINDS}")
        if self.kind == "mesh":
            if (
                self.vertices is None
                or np.asarray(self.vertices).ndim != 2
                or len(self.vertices) < 4
            ):
                raise ValueError("a mesh geom needs at least 4 vertices as an (N, 3) array")
        elif not self.size or any(s <= 0 or not math.isfinite(s) for s in self.size):
            raise ValueError(f"{self.kind} geom needs positive finite sizes, got {self.size}")

    def volume(self) -> float:
        """Geometric volume, used to share the object's mass among its geoms."""
        s = self.size
        if self.kind == "sphere":
            return 4.0 / 3.0 * math.pi * s[0] ** 3
        if self.kind == "cylinder":
            return math.pi * s[0] ** 2 * 2.0 * s[1]
        if self.kind == "capsule":
            return math.pi * s[0] ** 2 * 2.0 * s[1] + 4.0 / 3.0 * math.pi * s[0] ** 3
        if self.kind == "box":
            return 8.0 * s[0] * s[1] * s[2]
        if self.kind == "ellipsoid":
            return 4.0 / 3.0 * math.pi * s[0] * s[1] * s[2]
        from scipy.spatial import ConvexHull

        return float(ConvexHull(np.asarray(self.vertices, dtype=float)).volume)


@dataclass(frozen=True)
class ObjectSpec:
    """A graspable rigid object: geoms in its body frame, total mass (kg), sliding friction."""

    name: str
    geoms: tuple[GeomSpec, ...]
    mass: float
    friction: float = 0.8
    category: str = "misc"
    rgba: tuple[float, float, float, float] = (0.8, 0.4, 0.2, 1.0)

    def __post_init__(self) -> None:
        if not self.geoms:
            raise ValueError(f"object {self.name!r} has no geoms")
        if not (self.mass > 0 and math.isfinite(self.mass)):
            raise ValueError(f"object {self.name!r}: mass must be positive, got {self.mass}")
        if not (self.friction > 0 and math.isfinite(self.friction)):
            raise ValueError(
                f"object {self.name!r}: friction must be positive, got {self.friction}"
            )


def add_object(
    spec: mujoco.MjSpec,
    obj: ObjectSpec,
    pos: np.ndarray | tuple[float, float, float],
    quat: np.ndarray | tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
    body_name: str | None = None,
) -> str:
    """Attach ``obj`` to ``spec``'s world as a free body at ``pos``/``quat``; return its name.

    Geoms get names ``<body>/g<i>``; mesh assets ``<body>/mesh<i>``. The mass is shared among
    the geoms by volume so the inertia follows the shape.
    """
    name = body_name or obj.name
    body = spec.worldbody.add_body(
        name=name, pos=list(map(float, pos)), quat=list(map(float, quat))
    )
    body.add_freejoint(name=f"{name}/free")
    volumes = np.array([g.volume() for g in obj.geoms])
    masses = obj.mass * volumes / volumes.sum()
    for i, (geom, mass) in enumerate(zip(obj.geoms, masses, strict=True)):
        kwargs = dict(
            name=f"{name}/g{i}",
            type=_MJ_GEOM[geom.kind],
            pos=list(geom.pos),
            quat=list(geom.quat),
            mass=float(mass),
            friction=[obj.friction, TORSIONAL_FRICTION_M, ROLLING_FRICTION_M],
            condim=OBJECT_CONDIM,
            rgba=list(obj.rgba),
        )
        if geom.kind == "mesh":
            mesh_name = f"{name}/mesh{i}"
            mesh = spec.add_mesh(name=mesh_name)
            mesh.uservert = np.asarray(geom.vertices, dtype=np.float64).ravel().tolist()
            if geom.faces is not None:
                mesh.userface = np.asarray(geom.faces, dtype=np.int32).ravel().tolist()
            kwargs["meshname"] = mesh_name
        else:
            size = list(geom.size) + [0.0] * (3 - len(geom.size))
            kwargs["size"] = size
        body.add_geom(**kwargs)
    return name
