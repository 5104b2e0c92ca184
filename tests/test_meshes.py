"""--objects-dir: a folder of OBJ/STL meshes becomes objects; unusable files are named errors."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from shapegrasp_env.sim.mesh_loader import (
    MeshLoadError,
    MeshOptions,
    load_mesh_object,
    load_objects_dir,
)
from shapegrasp_env.sim.object_spec import add_object
from shapegrasp_env.sim.objects import graspable_size


@pytest.fixture(autouse=True)
def private_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """CoACD decompositions go to a fresh cache per test, not the user's."""
    monkeypatch.setenv("SHAPEGRASP_CACHE", str(tmp_path / "cache"))


def write_folder(tmp_path: Path) -> Path:
    trimesh.creation.box(extents=(0.06, 0.08, 0.12)).export(tmp_path / "carton.stl")
    trimesh.creation.cylinder(radius=0.03, height=0.1).export(tmp_path / "can.obj")
    # Drawn in millimetres, scaled by objects.yaml.
    trimesh.creation.icosphere(radius=40.0).export(tmp_path / "ball_mm.stl")
    (tmp_path / "objects.yaml").write_text(
        "ball_mm.stl: {scale: 0.001, mass: 0.2, friction: 0.3}\n"
    )
    (tmp_path / "notes.txt").write_text("not a mesh\n")
    return tmp_path


def test_folder_of_obj_and_stl_loads(tmp_path: Path) -> None:
    objs = load_objects_dir(write_folder(tmp_path))
    assert [o.name for o in objs] == ["ball_mm", "can", "carton"]
    by = {o.name: o for o in objs}
    np.testing.assert_allclose(graspable_size(by["carton"]).min_width, 0.06, atol=1e-6)
    assert graspable_size(by["ball_mm"]).min_width == pytest.approx(0.08, abs=0.003)  # scaled
    assert by["ball_mm"].mass == 0.2 and by["ball_mm"].friction == 0.3
    assert by["can"].mass == pytest.approx(
        400.0 * np.pi * 0.03**2 * 0.1, rel=0.05
    )  # default density
    spec = mujoco.MjSpec()
    for i, o in enumerate(objs):
        add_object(spec, o, (0.3 * i, 0, 0.2), body_name=o.name)
    model = spec.compile()
    assert model.nbody == 4


@pytest.mark.parametrize(
    ("name", "content", "reason"),
    [
        ("empty.obj", b"", "no triangles"),
        (
            "broken.stl",
            b"solid x\n facet normal 0 0 1\n outer loop\n vertex 1 2\nendsolid\n",
            "broken.stl",
        ),
        ("garbage.stl", bytes(range(256)) * 3, "garbage.stl"),
        ("flat.obj", b"v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0.1 0.1 0\nf 1 2 3\nf 2 4 3\n", "flat"),
        (
            "huge.obj",
            b"v 0 0 0\nv 50 0 0\nv 0 50 0\nv 0 0 50\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n",
            "metres",
        ),
    ],
)
def test_unusable_mesh_is_a_named_error(
    tmp_path: Path, name: str, content: bytes, reason: str
) -> None:
    (tmp_path / name).write_bytes(content)
    with pytest.raises(MeshLoadError) as err:
        load_objects_dir(tmp_path)
    assert name in str(err.value) and reason in str(err.value)


def test_bad_folder_and_options_are_named_errors(tmp_path: Path) -> None:
    with pytest.raises(MeshLoadError, match="no .obj or .stl"):
        load_objects_dir(tmp_path)
    with pytest.raises(MeshLoadError, match="not a directory"):
        load_objects_dir(tmp_path / "missing")
    write_folder(tmp_path)
    (tmp_path / "objects.yaml").write_text("nothere.stl: {scale: 2.0}\n")
    with pytest.raises(MeshLoadError, match="nothere.stl"):
        load_objects_dir(tmp_path)
    (tmp_path / "objects.yaml").write_text("can.obj: {scael: 2.0}\n")
    with pytest.raises(MeshLoadError, match="scael"):
        load_objects_dir(tmp_path)
    (tmp_path / "objects.yaml").write_text("can.obj: {mass: heavy}\n")
    with pytest.raises(MeshLoadError, match="mass"):
        load_objects_dir(tmp_path)


def _ring_mesh(path: Path) -> Path:
    trimesh.creation.annulus(r_min=0.03, r_max=0.05, height=0.04).export(path)
    return path


def _ray_down_hits(obj, xy) -> bool:
    spec = mujoco.MjSpec()
    add_object(spec, obj, (0, 0, 0))
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geomid = np.array([-1], dtype=np.int32)
    d = mujoco.mj_ray(
        model, data, np.array([xy[0], xy[1], 0.5]), np.array([0, 0, -1.0]), None, 1, -1, geomid
    )
    return d >= 0


def test_non_convex_mesh_is_its_convex_hull_by_default(tmp_path: Path) -> None:
    obj = load_mesh_object(_ring_mesh(tmp_path / "ring.stl"))
    assert len(obj.geoms) == 1
    assert _ray_down_hits(obj, (0.0, 0.0))  # the hole is filled: the documented limitation


@pytest.mark.skipif(importlib.util.find_spec("coacd") is None, reason="coacd not installed")
def test_decompose_keeps_the_hole_of_a_ring(tmp_path: Path) -> None:
    obj = load_mesh_object(_ring_mesh(tmp_path / "ring.stl"), options=None)
    parts = load_mesh_object(tmp_path / "ring.stl", MeshOptions(decompose=True, max_parts=8))
    assert len(parts.geoms) >= 3
    assert not _ray_down_hits(parts, (0.0, 0.0))  # through the hole
    assert _ray_down_hits(parts, (0.04, 0.0))  # the ring itself
    assert graspable_size(parts).max_extent == pytest.approx(
        graspable_size(obj).max_extent, abs=0.01
    )


EXAMPLE = (
    Path(__file__).resolve().parent.parent / "shapegrasp_env" / "assets" / "objects" / "example"
)


def test_shipped_example_pear_loads() -> None:
    pear = load_mesh_object(EXAMPLE / "pear.obj")
    size = graspable_size(pear)
    assert 0.06 < size.min_width < 0.08 and size.max_extent == pytest.approx(0.112, abs=0.002)


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("coacd") is None, reason="coacd not installed")
def test_shipped_example_folder_keeps_the_bowls_cavity() -> None:
    objs = {o.name: o for o in load_objects_dir(EXAMPLE)}
    bowl = objs["bowl_mm"]
    assert graspable_size(bowl).max_extent == pytest.approx(0.13, abs=0.005)  # scaled from mm
    spec = mujoco.MjSpec()
    add_object(spec, bowl, (0, 0, 0))
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geomid = np.array([-1], dtype=np.int32)
    top = 0.5
    d = mujoco.mj_ray(
        model, data, np.array([0, 0, top]), np.array([0, 0, -1.0]), None, 1, -1, geomid
    )
    rim = mujoco.mj_ray(
        model, data, np.array([0.062, 0, top]), np.array([0, 0, -1.0]), None, 1, -1, geomid
    )
    assert d - rim > 0.03  # down the axis the ray reaches the inner bottom, 44 mm below the rim
