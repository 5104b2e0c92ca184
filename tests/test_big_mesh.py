"""Big user meshes: per-reset work cached, the same physics, a named limit, and decimation."""

from __future__ import annotations

import struct
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
import scipy.spatial
import trimesh

from shapegrasp_env.benchmarks.bigmesh import ellipsoid_mesh
from shapegrasp_env.sim import mesh_loader, scene
from shapegrasp_env.sim.decimate import decimate, decimate_file
from shapegrasp_env.sim.generator import generate_objects
from shapegrasp_env.sim.mesh_loader import MeshLoadError, load_mesh_object
from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec, add_object

ROOT = Path(__file__).resolve().parents[1]


def _ellipsoid_object(triangles: int, seed: int) -> ObjectSpec:
    """A convex mesh object, rotated by ``seed`` so its content (and cache entry) is its own."""
    v, f = ellipsoid_mesh(triangles)
    rot = scipy.spatial.transform.Rotation.random(random_state=seed).as_matrix()
    return ObjectSpec("big", (GeomSpec("mesh", vertices=v @ rot.T, faces=f),), mass=0.3)


def _placed(obj: ObjectSpec) -> list[scene.PlacedObject]:
    x, y = scene.OBJECT_SITE_XY
    return [scene.PlacedObject(obj, (x, y, scene.TABLE_TOP_Z + 0.07))]


def _cpu_s(fn) -> float:
    start = time.process_time()
    fn()
    return time.process_time() - start


def test_repeated_scene_builds_reuse_the_processed_mesh() -> None:
    """A 40k-triangle object: the first build processes the mesh (~0.3 s of CPU), every later
    one (each env reset) finds it in MuJoCo's cache and costs a small fraction of that
    (compared within the run: an absolute bound failed on a loaded machine)."""
    obj = _ellipsoid_object(40_000, seed=1)
    placed = _placed(obj)
    first = _cpu_s(lambda: scene.build_scene("table", placed))
    again = [_cpu_s(lambda: scene.build_scene("table", placed)) for _ in range(3)]
    assert max(again) < first / 3, (first, again)


def test_object_volume_is_computed_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """The mesh's hull volume (which shares the mass among geoms) is not redone per scene."""
    obj = _ellipsoid_object(2_000, seed=2)
    calls = []
    real = scipy.spatial.ConvexHull

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(scipy.spatial, "ConvexHull", counting)
    for _ in range(3):
        add_object(mujoco.MjSpec(), obj, (0.0, 0.0, 0.0))
    assert len(calls) == 1


def _user_vertices_model(obj: ObjectSpec) -> mujoco.MjModel:
    """``obj`` compiled the plain way (``uservert``/``userface``), as before the cache."""
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="o")
    body.add_freejoint()
    volumes = np.array([g.volume() for g in obj.geoms])
    masses = obj.mass * volumes / volumes.sum()
    for i, (geom, mass) in enumerate(zip(obj.geoms, masses, strict=True)):
        mesh = spec.add_mesh(name=f"m{i}")
        mesh.uservert = np.asarray(geom.vertices, dtype=np.float64).ravel().tolist()
        if geom.faces is not None:
            mesh.userface = np.asarray(geom.faces, dtype=np.int32).ravel().tolist()
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"m{i}", pos=list(geom.pos),
                      quat=list(geom.quat), mass=float(mass))  # fmt: skip
    return spec.compile()


def test_cached_meshes_compile_to_the_same_physics() -> None:
    """Meshes as cached assets compile to exactly the model of the plain mesh data: generated
    convex meshes (vertices only: MuJoCo takes their hull) and a mesh with its faces."""
    meshes = [o for o in generate_objects(20, seed=1) if all(g.kind == "mesh" for g in o.geoms)]
    assert len(meshes) >= 3
    for obj in [*meshes[:3], _ellipsoid_object(3_000, seed=3)]:
        spec = mujoco.MjSpec()
        add_object(spec, obj, (0.0, 0.0, 0.0), body_name="o")
        new, old = spec.compile(), _user_vertices_model(obj)
        for key in ("mesh_vert", "mesh_face", "mesh_normal", "mesh_graph", "mesh_pos",
                    "mesh_quat", "body_mass", "body_inertia", "body_ipos", "body_iquat",
                    "geom_pos", "geom_quat", "geom_size", "geom_rbound", "geom_aabb"):  # fmt: skip
            assert np.array_equal(getattr(new, key), getattr(old, key)), (obj.name, key)


def _write_binary_stl(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    tri = vertices[faces].astype(np.float32)
    with open(path, "wb") as out:
        out.write(b"\0" * 80 + struct.pack("<I", len(faces)))
        rec = np.zeros(len(faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
        rec["v"] = tri
        out.write(rec.tobytes())


def _outward(triangles: int) -> tuple[np.ndarray, np.ndarray]:
    v, f = ellipsoid_mesh(triangles)
    mesh = trimesh.Trimesh(v, f, process=False)
    mesh.fix_normals()
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def test_a_mesh_over_the_limit_is_refused_naming_count_limit_and_helper(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(mesh_loader, "MAX_TRIANGLES", 1_000)
    v, f = _outward(3_000)
    path = tmp_path / "dense.stl"
    _write_binary_stl(path, v, f)
    with pytest.raises(MeshLoadError) as err:
        load_mesh_object(path)
    msg = str(err.value)
    assert str(path) in msg and "3,000 triangles" in msg and "1,000" in msg
    assert "python -m shapegrasp_env.sim.decimate" in msg
    # what the message says to do works: the decimated file loads, at about the same size
    small = tmp_path / "small.stl"
    before, after = decimate_file(path, small, 500)
    assert before == 3_000 and 400 <= after <= 500
    obj = load_mesh_object(small)
    assert obj.mass == pytest.approx(400.0 * 4.0 / 3.0 * np.pi * 0.04 * 0.04 * 0.06, rel=0.05)


def test_the_default_limit_admits_the_benchmarked_200k_triangles() -> None:
    assert mesh_loader.MAX_TRIANGLES >= 200_000


def test_decimation_keeps_bounding_box_volume_and_winding() -> None:
    v, f = _outward(40_000)
    dv, df = decimate(v, f, 4_000)
    assert 0.9 * 4_000 <= len(df) <= 4_000
    dense, coarse = trimesh.Trimesh(v, f, process=False), trimesh.Trimesh(dv, df, process=False)
    extent = v.max(axis=0) - v.min(axis=0)
    assert np.allclose(dv.max(axis=0) - dv.min(axis=0), extent, rtol=0.01)
    assert np.allclose(0.5 * (dv.max(axis=0) + dv.min(axis=0)), 0.0, atol=0.01 * extent.max())
    assert coarse.volume == pytest.approx(dense.volume, rel=0.02)  # positive: wound outward
    assert np.array_equal(decimate(v, f, len(f))[1], f)  # under the target: unchanged


def test_decimate_cli_writes_the_file_and_refuses_bad_input(tmp_path: Path) -> None:
    v, f = _outward(2_000)
    src = tmp_path / "in.stl"
    _write_binary_stl(src, v, f)
    cmd = [sys.executable, "-m", "shapegrasp_env.sim.decimate"]
    done = subprocess.run([*cmd, str(src), str(tmp_path / "out.obj"), "--faces", "300"],
                          capture_output=True, text=True, cwd=ROOT, timeout=60)  # fmt: skip
    assert done.returncode == 0, done.stderr
    out = trimesh.load(tmp_path / "out.obj", force="mesh")
    assert 0 < len(out.faces) <= 300
    for args in ([str(tmp_path / "missing.stl"), str(tmp_path / "o.stl"), "--faces", "10"],
                 [str(src), str(tmp_path / "o.ply"), "--faces", "10"],
                 [str(src), str(tmp_path / "o.stl"), "--faces", "2"]):  # fmt: skip
        bad = subprocess.run([*cmd, *args], capture_output=True, text=True, cwd=ROOT, timeout=60)
        assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
