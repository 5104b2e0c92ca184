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
physics and sensing. CoACD runs in a child process with a time limit (``decompose_timeout_s``)
and its result is cached on disk (``sim/decomposition.py``), so only the first load of a mesh
pays its seconds.

Checked at load: at most ``MAX_TRIANGLES`` triangles (more is an error that names the
decimation helper, ``python -m shapegrasp_env.sim.decimate``); every vertex finite (a NaN/inf
coordinate is an error, never dropped); a closed mesh wound inside out (negative volume) or
inconsistently is re-wound with a ``MeshWarning``; a mass computed from a volume that is not
positive or under ``MIN_VOLUME_M3`` is an error; every option is in its range. A file that
cannot be used raises ``MeshLoadError`` naming the file and the reason.
"""

from __future__ import annotations

import importlib.util
import math
import warnings
from dataclasses import dataclass, fields
from pathlib import Path

import mujoco
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from shapegrasp_env.config import ConfigError, from_mapping, load_yaml
from shapegrasp_env.sim.decomposition import CoacdParams, DecompositionError, decompose
from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec, add_object

MESH_SUFFIXES = (".obj", ".stl")
OPTIONS_FILE = "objects.yaml"
DEFAULT_DENSITY = 400.0  # kg/m^3: between hollow household items and solid plastic
MIN_EXTENT_M = 0.005
MAX_EXTENT_M = 1.0  # anything larger is almost surely not in metres
MIN_VOLUME_M3 = 1e-8  # 10 mm^3 (4 mg at the default density): a mass from less is not real
# Most triangles in a mesh file. Env resets measured on the busy 2-core machine (convex
# meshes, the worst case: every vertex on the hull): 200k triangles 0.5 s CPU, +0.53 GB RSS;
# 300k 0.7 s, +0.7-0.76 GB; 600k 2.0 s, +1.1 GB (over the 2 s / 1 GB targets).
MAX_TRIANGLES = 300_000


class MeshLoadError(ValueError):
    """A mesh file cannot be used as an object; the message names the file and why."""


class MeshWarning(UserWarning):
    """A mesh was repaired while loading (e.g. re-wound); the message says what was done."""


@dataclass(frozen=True)
class MeshOptions:
    """Per-file options from ``objects.yaml``."""

    scale: float = 1.0  # multiplies the coordinates (0.001 for millimetres)
    mass: float | None = None  # kg; default: DEFAULT_DENSITY x volume
    friction: float = 0.8
    decompose: bool = False  # convex decomposition with CoACD instead of the convex hull
    max_parts: int = 16  # CoACD: at most this many convex parts
    concavity: float = 0.05  # CoACD threshold (smaller: more faithful, more parts)
    decompose_timeout_s: float = 300.0  # CoACD is stopped (an error) after this long


# Valid ranges (inclusive) of the numeric options; CoACD's threshold range is its own
# documented one (0.01-1): outside it CoACD may never terminate.
OPTION_RANGES: dict[str, tuple[float, float]] = {
    "scale": (1e-6, 1e3),
    "mass": (1e-3, 50.0),
    "friction": (0.01, 3.0),
    "max_parts": (1, 128),
    "concavity": (0.01, 1.0),
    "decompose_timeout_s": (1.0, 3600.0),
}


def check_options(opts: MeshOptions, where: str) -> None:
    """Raise ``MeshLoadError`` naming ``where`` and the key for a value out of its range."""
    for f in fields(MeshOptions):
        value = getattr(opts, f.name)
        if f.name not in OPTION_RANGES or value is None:
            continue
        lo, hi = OPTION_RANGES[f.name]
        if not (math.isfinite(value) and lo <= value <= hi):
            raise MeshLoadError(f"{where}.{f.name}: must be in [{lo:g}, {hi:g}], got {value!r}")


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
        check_options(opts, f"{opt_path}:{name}")
        out[name] = opts
    return out


def _read_mesh(path: Path):
    """The file's triangles, refused if any vertex is not finite (trimesh would drop it)."""
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for malformed files
        raise MeshLoadError(f"{path}: cannot be read as a mesh: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.vertices) == 0 or len(mesh.faces) == 0:
        raise MeshLoadError(f"{path}: contains no triangles (empty or not a mesh)")
    if len(mesh.faces) > MAX_TRIANGLES:
        raise MeshLoadError(
            f"{path}: has {len(mesh.faces):,} triangles, more than the limit of "
            f"{MAX_TRIANGLES:,} (resets would take seconds and gigabytes); decimate it and use "
            f"the result in its place: python -m shapegrasp_env.sim.decimate {path} "
            f"OUT{path.suffix.lower()} --faces {MAX_TRIANGLES // 2}"
        )
    raw = np.asarray(mesh.vertices, dtype=np.float64)
    bad = ~np.isfinite(raw).all(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise MeshLoadError(
            f"{path}: {int(bad.sum())} vertex/vertices with non-finite coordinates (NaN or "
            f"inf), the first is vertex {first} = {tuple(float(v) for v in raw[first])}"
        )
    return mesh.process()


def _solid_volume(path: Path, mesh, scale: float, hull_volume: float) -> float:
    """Volume (m^3) the mass is computed from: the closed mesh's, re-wound if needed.

    An open mesh has no inside, so its convex hull's volume is used (as for its collision
    shape). A closed one wound inconsistently or inside out (negative volume: inverted
    normals) is re-wound, with a ``MeshWarning``. Overlapping shells can sum to more than the
    hull holds, so the result is at most the hull's volume.
    """
    if not mesh.is_watertight:
        return hull_volume
    if not mesh.is_winding_consistent or mesh.volume < 0:
        was = "inconsistently wound" if not mesh.is_winding_consistent else "wound inside out"
        mesh.fix_normals()
        warnings.warn(
            f"{path}: {was} (volume {float(mesh.volume) * scale**3:.3g} m^3 after re-winding); "
            "its faces were re-wound outward",
            MeshWarning,
            stacklevel=3,
        )
    return min(float(mesh.volume) * scale**3, hull_volume)


def load_mesh_object(path: str | Path, options: MeshOptions | None = None) -> ObjectSpec:
    """The object of one mesh file (see the module docstring for what is checked)."""
    path = Path(path)
    opts = options or MeshOptions()
    check_options(opts, f"{path}: options")
    if not path.is_file():
        raise MeshLoadError(f"{path}: no such file")
    mesh = _read_mesh(path)
    verts = np.asarray(mesh.vertices, dtype=np.float64) * opts.scale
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
    volume = _solid_volume(path, mesh, opts.scale, float(hull.volume))
    if opts.mass is None and not volume >= MIN_VOLUME_M3:
        raise MeshLoadError(
            f"{path}: its volume {volume:.3g} m^3 is under {MIN_VOLUME_M3:g} m^3, too small for "
            f"a mass from density; check the mesh, or give 'mass' for it in {OPTIONS_FILE}"
        )

    if opts.decompose:
        geoms = _decompose(path, verts, np.asarray(mesh.faces), opts)
    else:
        geoms = (GeomSpec("mesh", vertices=verts[hull.vertices]),)
    mass = opts.mass if opts.mass is not None else DEFAULT_DENSITY * volume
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
    if importlib.util.find_spec("coacd") is None:
        raise MeshLoadError(
            f"{path}: 'decompose: true' needs the coacd package (pip install coacd)"
        )
    params = CoacdParams(concavity=opts.concavity, max_parts=opts.max_parts)
    try:
        parts = decompose(path.name, verts, faces, params, opts.decompose_timeout_s)
    except DecompositionError as exc:
        raise MeshLoadError(f"{path}: {exc}") from exc
    geoms = [GeomSpec("mesh", vertices=pv) for pv in parts if _hull_volume(pv) > 1e-10]
    if not geoms:
        raise MeshLoadError(f"{path}: convex decomposition produced no usable parts")
    return tuple(geoms)


def _hull_volume(points: np.ndarray) -> float:
    """Convex hull volume of ``points``; 0 for fewer than 4 or coplanar points."""
    if len(points) < 4:
        return 0.0
    try:
        return float(ConvexHull(points).volume)
    except QhullError:
        return 0.0


def _check_compiles(path: Path, obj: ObjectSpec) -> None:
    """Compile the object alone so MuJoCo's objections surface here, naming the file."""
    spec = mujoco.MjSpec()
    add_object(spec, obj, (0.0, 0.0, 0.0))
    try:
        spec.compile()
    except Exception as exc:
        raise MeshLoadError(f"{path}: MuJoCo cannot compile it: {exc}") from exc
