"""User objects from a folder of meshes (``--objects-dir``).

Every ``.obj`` / ``.stl`` file in the folder (not its subfolders) is one object, in metres;
other files are ignored. An optional ``objects.yaml`` in the folder gives per-file options::

    mug.stl: {scale: 0.001, mass: 0.3, friction: 0.6}   # a mesh drawn in millimetres
    horse.obj: {decompose: true}                         # non-convex: split into convex parts

Non-convex meshes: MuJoCo collides with a mesh's convex hull, so by default an object is the
convex hull of its mesh; the sensor renders the same hull, so what the robot sees is what it
can touch. A cup then has no opening and a banana no bend: that is the documented limitation.
With ``decompose: true`` the mesh is split by CoACD (approximate convex decomposition, Wei et
al. 2022, PyPI ``coacd``) into convex parts, one geom each, which keeps concavities for both
physics and sensing (a second or so per mesh).

A file that cannot be used raises ``MeshLoadError`` naming the file and the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from shapegrasp_env.config import ConfigError, from_mapping, load_yaml
from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec, add_object

MESH_SUFFIXES = (".obj", ".stl")
OPTIONS_FILE = "objects.yaml"
DEFAULT_DENSITY = 400.0  # kg/m^3: between hollow household items and solid plastic
MIN_EXTENT_M = 0.005
MAX_EXTENT_M = 1.0  # anything larger is almost surely not in metres


class MeshLoadError(ValueError):
    """A mesh file cannot be used as an object; the message names the file and why."""


@dataclass(frozen=True)
class MeshOptions:
    """Per-file options from ``objects.yaml``."""

    scale: float = 1.0  # multiplies the coordinates (0.001 for millimetres)
    mass: float | None = None  # kg; default: DEFAULT_DENSITY x volume
    friction: float = 0.8
    decompose: bool = False  # convex decomposition with CoACD instead of the convex hull
    max_parts: int = 16  # CoACD: at most this many convex parts
    concavity: float = 0.05  # CoACD threshold (smaller: more faithful, more parts)


def load_objects_dir(path: str | Path) -> list[ObjectSpec]:
    """One ``ObjectSpec`` per ``.obj``/``.stl`` file in ``path``, sorted by file name."""
    folder = Path(path)
    if not folder.is_dir():
        raise MeshLoadError(f"{folder}: not a directory")
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in MESH_SUFFIXES)
    if not files:
        raise MeshLoadError(f"{folder}: no .obj or .stl files in it")
    options = _read_options(folder, {p.name for p in files})
    return [load_mesh_object(p, options.get(p.name, MeshOptions())) for p in files]


def _read_options(folder: Path, mesh_names: set[str]) -> dict[str, MeshOptions]:
    opt_path = folder / OPTIONS_FILE
    if not opt_path.exists():
        return {}
    try:
        raw = load_yaml(opt_path)
    except (ConfigError, Exception) as exc:  # yaml.YAMLError and friends
        raise MeshLoadError(f"{opt_path}: cannot be read: {exc}") from exc
    unknown = sorted(set(raw) - mesh_names)
    if unknown:
        raise MeshLoadError(
            f"{opt_path}: no mesh file named {', '.join(map(str, unknown))} in {folder} "
            f"(meshes: {', '.join(sorted(mesh_names))})"
        )
    out = {}
    for name, entry in raw.items():
        try:
            opts = from_mapping(MeshOptions, entry, path=f"{OPTIONS_FILE}:{name}")
        except ConfigError as exc:
            raise MeshLoadError(f"{opt_path}: {exc}") from exc
        if not (opts.scale > 0 and math.isfinite(opts.scale)):
            raise MeshLoadError(f"{opt_path}: {name}: scale must be positive, got {opts.scale}")
        out[name] = opts
    return out


def _read_mesh(path: Path):
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh", process=True)
    except Exception as exc:  # trimesh raises many types for malformed files
        raise MeshLoadError(f"{path}: cannot be read as a mesh: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.vertices) == 0 or len(mesh.faces) == 0:
        raise MeshLoadError(f"{path}: contains no triangles (empty or not a mesh)")
    return mesh


def load_mesh_object(path: str | Path, options: MeshOptions | None = None) -> ObjectSpec:
    """The object of one mesh file (see the module docstring for what is checked)."""
    path = Path(path)
    opts = options or MeshOptions()
    if not path.is_file():
        raise MeshLoadError(f"{path}: no such file")
    mesh = _read_mesh(path)
    verts = np.asarray(mesh.vertices, dtype=np.float64) * opts.scale
    if not np.all(np.isfinite(verts)):
        raise MeshLoadError(f"{path}: has non-finite vertex coordinates")
    extent = float((verts.max(axis=0) - verts.min(axis=0)).max())
    if extent > MAX_EXTENT_M:
        raise MeshLoadError(
            f"{path}: is {extent:.3g} m across; meshes must be in metres "
            f"(for millimetres set 'scale: 0.001' for it in {OPTIONS_FILE})"
        )
    if extent < MIN_EXTENT_M:
        raise MeshLoadError(
            f"{path}: is only {extent * 1000:.2g} mm across (too small; check its scale)"
        )
    centre = 0.5 * (verts.max(axis=0) + verts.min(axis=0))
    verts = verts - centre
    try:
        hull = ConvexHull(verts)
    except QhullError as exc:
        raise MeshLoadError(f"{path}: is flat or degenerate (its points span no volume)") from exc
    if hull.volume < 1e-9:
        raise MeshLoadError(f"{path}: is flat or degenerate (volume {hull.volume:.2g} m^3)")

    if opts.decompose:
        geoms = _decompose(path, verts, np.asarray(mesh.faces), opts)
    else:
        geoms = (GeomSpec("mesh", vertices=verts[hull.vertices]),)
    volume = float(mesh.volume * opts.scale**3) if mesh.is_watertight else float(hull.volume)
    mass = opts.mass if opts.mass is not None else DEFAULT_DENSITY * max(volume, 1e-9)
    try:
        obj = ObjectSpec(
            path.stem, geoms, mass=float(mass), friction=opts.friction, category="user_mesh"
        )
    except ValueError as exc:
        raise MeshLoadError(f"{path}: {exc}") from exc
    _check_compiles(path, obj)
    return obj


def _decompose(
    path: Path, verts: np.ndarray, faces: np.ndarray, opts: MeshOptions
) -> tuple[GeomSpec, ...]:
    try:
        import coacd
    except ImportError as exc:
        raise MeshLoadError(
            f"{path}: 'decompose: true' needs the coacd package (pip install coacd)"
        ) from exc
    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(verts, faces), threshold=opts.concavity, max_convex_hull=opts.max_parts
    )
    geoms = []
    for part_verts, _ in parts:
        pv = np.asarray(part_verts, dtype=np.float64)
        if len(pv) >= 4 and ConvexHull(pv).volume > 1e-10:
            geoms.append(GeomSpec("mesh", vertices=pv))
    if not geoms:
        raise MeshLoadError(f"{path}: convex decomposition produced no usable parts")
    return tuple(geoms)


def _check_compiles(path: Path, obj: ObjectSpec) -> None:
    """Compile the object alone so MuJoCo's objections surface here, naming the file."""
    spec = mujoco.MjSpec()
    add_object(spec, obj, (0.0, 0.0, 0.0))
    try:
        spec.compile()
    except Exception as exc:
        raise MeshLoadError(f"{path}: MuJoCo cannot compile it: {exc}") from exc
