"""What an object is, independent of where it comes from (named, generated, user mesh).

An ``ObjectSpec`` is a rigid body made of one or more collision geoms (primitives or convex
meshes) with a total mass and a friction coefficient. ``add_object`` attaches it to a
``mujoco.MjSpec`` as a free body, which is how every scene gets its objects.

Scenes are compiled anew every episode, so what a mesh costs to compile is paid at every reset:
MuJoCo's convex hull, inertia and ray-casting tree of a 200k-triangle mesh take ~1.4 s of CPU.
So a mesh geom is handed to MuJoCo as a binary ``.msh`` asset named by a hash of its content
(``GeomSpec.mesh_asset``), which MuJoCo's asset cache (500 MB by default) recognises: it
processes each distinct mesh once per process and reuses the result in every later compile
(the same float32 vertices and faces as ``uservert``/``userface``, so the compiled model is the
same). The volume used to share an object's mass (a convex hull for meshes) is likewise
computed once per geom.
"""

from __future__ import annotations

import hashlib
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

# In-memory folder of the mesh assets. An absolute name is used as it is, not joined to a
# scene file's folder, so every spec (a scene, the loader's check) shares one cache entry.
MESH_ASSET_DIR = "/shapegrasp_meshes"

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
        """Geometric volume, used to share the object's mass among its geoms (computed once)."""
        return self._memo("_volume", self._compute_volume)

    def mesh_asset(self) -> tuple[str, bytes]:
        """This mesh geom's ``mesh_asset`` (name, content), built once per geom."""
        if self.kind != "mesh":
            raise ValueError(f"a {self.kind} geom has no mesh asset")
        return self._memo("_mesh_asset", self._build_mesh_asset)

    def _memo(self, key: str, compute):
        """``compute()`` once per geom, kept on the (frozen) instance under ``key``."""
        cached = self.__dict__.get(key)
        if cached is None:
            cached = compute()
            object.__setattr__(self, key, cached)
        return cached

    def _build_mesh_asset(self) -> tuple[str, bytes]:
        return mesh_asset(self.vertices, self.faces)

    def _compute_volume(self) -> float:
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


def mesh_asset(vertices: np.ndarray, faces: np.ndarray | None) -> tuple[str, bytes]:
    """A mesh as MuJoCo's binary ``.msh`` file: (name from a hash of it, content).

    The layout is MuJoCo's: int32 counts (vertices, normals, texture coordinates, faces), then
    float32 vertices and int32 faces; no faces lets MuJoCo take the convex hull's, as for
    ``uservert`` alone. Put it in a spec's ``assets`` and name it as a mesh's ``file``: MuJoCo
    then processes each distinct mesh once per process (its asset cache).
    """
    vert = np.ascontiguousarray(vertices, dtype=np.float32).reshape(-1, 3)
    face = np.zeros((0, 3), np.int32) if faces is None else np.ascontiguousarray(faces, np.int32)
    header = np.array([len(vert), 0, 0, len(face)], dtype=np.int32)
    content = header.tobytes() + vert.tobytes() + face.tobytes()
    return f"{MESH_ASSET_DIR}/{hashlib.sha256(content).hexdigest()[:32]}.msh", content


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

    Geoms get names ``<body>/g<i>``; mesh assets ``<body>/mesh<i>`` (read from the spec's
    in-memory files, see the module docstring). The mass is shared among the geoms by volume
    so the inertia follows the shape.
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
            file_name, content = geom.mesh_asset()
            spec.assets = {**spec.assets, file_name: content}  # MuJoCo caches it by content
            spec.add_mesh(name=mesh_name, file=file_name)
            kwargs["meshname"] = mesh_name
        else:
            size = list(geom.size) + [0.0] * (3 - len(geom.size))
            kwargs["size"] = size
        body.add_geom(**kwargs)
    return name
