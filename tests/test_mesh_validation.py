"""Bad meshes are refused or repaired, never loaded with wrong physics; CoACD is bounded, cached.

Issue 14 item 5 (non-finite vertices, inverted winding, tiny volumes), item 6 (CoACD parameter
ranges and a time limit CoACD cannot ignore) and issue 13 (the decomposition cached on disk).
"""

from __future__ import annotations

import importlib.util
import struct
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from shapegrasp_env.sim import decomposition
from shapegrasp_env.sim.decomposition import CoacdParams, DecompositionError
from shapegrasp_env.sim.mesh_loader import (
    DEFAULT_DENSITY,
    MeshLoadError,
    MeshOptions,
    MeshWarning,
    load_mesh_object,
    load_objects_dir,
)

needs_coacd = pytest.mark.skipif(
    importlib.util.find_spec("coacd") is None, reason="coacd not installed"
)
BOX_SIDE = 0.1  # m: a 1-litre box, 0.4 kg at the default density


@pytest.fixture(autouse=True)
def private_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Each test decomposes into its own cache folder."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("SHAPEGRASP_CACHE", str(cache))
    return cache


def box(side: float = BOX_SIDE) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=(side, side, side))


def write_binary_stl(path: Path, verts: np.ndarray, faces: np.ndarray) -> Path:
    """A binary STL written byte by byte, so NaNs reach the file as they are."""
    with path.open("wb") as f:
        f.write(b"\0" * 80 + struct.pack("<I", len(faces)))
        for tri in faces:
            f.write(struct.pack("<3f", 0.0, 0.0, 0.0))
            for v in verts[tri]:
                f.write(struct.pack("<3f", *v))
            f.write(b"\0\0")
    return path


def write_obj(path: Path, verts: np.ndarray, faces: np.ndarray) -> Path:
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in verts.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces.tolist()]
    path.write_text("\n".join(lines) + "\n")
    return path


# --------------------------------------------------------------- winding and volume
@pytest.mark.parametrize("suffix", [".stl", ".obj"])
def test_inside_out_box_is_rewound_with_a_warning_and_gets_its_true_mass(
    tmp_path: Path, suffix: str
) -> None:
    inverted = box()
    inverted.invert()
    assert inverted.volume < 0  # the file really is wound inside out
    path = tmp_path / f"inverted{suffix}"
    inverted.export(path)
    with pytest.warns(MeshWarning, match="inside out"):
        obj = load_mesh_object(path)
    assert obj.mass == pytest.approx(DEFAULT_DENSITY * BOX_SIDE**3, rel=1e-6)  # 0.4 kg


def test_inconsistently_wound_box_is_rewound(tmp_path: Path) -> None:
    mesh = box()
    faces = mesh.faces.copy()
    faces[:3] = faces[:3, ::-1]  # three faces flipped: no longer a consistent orientation
    path = write_obj(tmp_path / "patchy.obj", mesh.vertices, faces)
    with pytest.warns(MeshWarning, match="inconsistently wound"):
        obj = load_mesh_object(path)
    assert obj.mass == pytest.approx(DEFAULT_DENSITY * BOX_SIDE**3, rel=1e-6)


def test_correctly_wound_box_loads_without_warning(tmp_path: Path) -> None:
    box().export(tmp_path / "good.stl")
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshWarning)
        obj = load_mesh_object(tmp_path / "good.stl")
    assert obj.mass == pytest.approx(DEFAULT_DENSITY * BOX_SIDE**3, rel=1e-6)


def test_mass_from_a_tiny_volume_is_an_error(tmp_path: Path) -> None:
    # Two closed 1-mm cubes 5 cm apart: the hull spans a volume, the solid is 2e-9 m^3.
    tet = trimesh.creation.box(extents=(1e-3, 1e-3, 1e-3))
    far = tet.copy()
    far.apply_translation((0.05, 0.01, 0.01))
    path = tmp_path / "specks.stl"
    trimesh.util.concatenate([tet, far]).export(path)
    with pytest.raises(MeshLoadError, match=r"specks\.stl.*volume .* too small"):
        load_mesh_object(path)
    obj = load_mesh_object(path, MeshOptions(mass=0.05))  # a given mass needs no volume
    assert obj.mass == 0.05


# --------------------------------------------------------------- non-finite vertices
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_vertex_in_binary_stl_is_a_named_error(tmp_path: Path, bad: float) -> None:
    mesh = box()
    verts = mesh.vertices.copy()
    verts[5, 1] = bad
    path = write_binary_stl(tmp_path / "holey.stl", verts, mesh.faces)
    assert path.read_bytes()[:5] != b"solid"  # binary, not ASCII
    with pytest.raises(MeshLoadError, match=r"holey\.stl: .*non-finite coordinates"):
        load_mesh_object(path)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_vertex_in_obj_is_a_named_error(tmp_path: Path, bad: float) -> None:
    mesh = box()
    verts = mesh.vertices.copy()
    verts[0, 0] = bad
    path = write_obj(tmp_path / "holey.obj", verts, mesh.faces)
    with pytest.raises(MeshLoadError, match=r"holey\.obj: .*non-finite coordinates.*vertex 0"):
        load_mesh_object(path)


def test_non_finite_vertex_fails_the_folder_naming_the_file(tmp_path: Path) -> None:
    box().export(tmp_path / "fine.stl")
    mesh = box()
    verts = mesh.vertices.copy()
    verts[2, 2] = np.nan
    write_obj(tmp_path / "broken.obj", verts, mesh.faces)
    with pytest.raises(MeshLoadError, match=r"broken\.obj: .*NaN or inf"):
        load_objects_dir(tmp_path)


# --------------------------------------------------------------- option ranges
@pytest.mark.parametrize(
    ("entry", "key"),
    [
        ("{decompose: true, concavity: -1}", "concavity"),
        ("{concavity: 5.0}", "concavity"),
        ("{decompose: true, max_parts: 0}", "max_parts"),
        ("{max_parts: -1}", "max_parts"),
        ("{friction: .nan}", "friction"),
        ("{friction: -0.5}", "friction"),
        ("{mass: -1.0}", "mass"),
        ("{mass: .inf}", "mass"),
        ("{scale: 0.0}", "scale"),
        ("{decompose_timeout_s: 0}", "decompose_timeout_s"),
    ],
)
def test_option_out_of_range_is_refused_naming_the_key(
    tmp_path: Path, entry: str, key: str
) -> None:
    box().export(tmp_path / "cube.stl")
    (tmp_path / "objects.yaml").write_text(f"cube.stl: {entry}\n")
    t0 = time.perf_counter()
    # Non-finite numbers are caught by the config loader, ranges here: both name the key.
    with pytest.raises(MeshLoadError, match=rf"objects\.yaml:cube\.stl\.{key}: "):
        load_objects_dir(tmp_path)
    assert time.perf_counter() - t0 < 5.0  # refused before any CoACD run


def test_programmatic_options_are_range_checked_too(tmp_path: Path) -> None:
    box().export(tmp_path / "cube.stl")
    with pytest.raises(MeshLoadError, match=r"cube\.stl: options\.concavity"):
        load_mesh_object(tmp_path / "cube.stl", MeshOptions(decompose=True, concavity=-1.0))


# --------------------------------------------------------------- CoACD time limit
@needs_coacd
def test_coacd_stuck_on_a_bad_threshold_is_stopped_at_the_limit() -> None:
    """concavity -1 makes CoACD run for ever (issue 14: > 8 min on a box); the limit holds."""
    mesh = box()
    t0 = time.perf_counter()
    with pytest.raises(DecompositionError, match=r"cube\.stl within the 2 s limit"):
        decomposition.run_coacd_subprocess(
            "cube.stl", mesh.vertices, mesh.faces, CoacdParams(-1.0, 8), timeout_s=2.0
        )
    assert time.perf_counter() - t0 < 10.0


def _children(pid: int) -> list[int]:
    """Process ids whose parent is ``pid`` (from /proc)."""
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.append(int(stat.parent.name))
    return kids


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@needs_coacd
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux death signal")
def test_coacd_child_dies_with_its_parent(tmp_path: Path) -> None:
    """A killed loader leaves no CoACD process running (issue 14: orphaned workers)."""
    script = tmp_path / "parent.py"
    script.write_text(
        "import trimesh\n"
        "from shapegrasp_env.sim import decomposition\n"
        "m = trimesh.creation.box(extents=(0.1, 0.1, 0.1))\n"
        "decomposition.run_coacd_subprocess('cube.stl', m.vertices, m.faces,\n"
        "    decomposition.CoacdParams(-1.0, 8), timeout_s=300)\n"
    )
    parent = subprocess.Popen([sys.executable, str(script)])
    try:
        deadline = time.perf_counter() + 30
        while not _children(parent.pid) and time.perf_counter() < deadline:
            time.sleep(0.05)
        (child,) = _children(parent.pid)
        time.sleep(1.0)  # the child is inside CoACD, which would run for ever
        assert _running(child)
    finally:
        parent.kill()
        parent.wait()
    deadline = time.perf_counter() + 10
    while _running(child) and time.perf_counter() < deadline:
        time.sleep(0.05)
    assert not _running(child), f"CoACD child {child} outlived its killed parent"


@needs_coacd
def test_load_reports_a_decomposition_past_its_limit(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(
        decomposition,
        "worker_command",
        lambda src, dst: [sys.executable, "-c", "import time; time.sleep(120)"],
    )
    box().export(tmp_path / "cube.stl")
    t0 = time.perf_counter()
    with pytest.raises(MeshLoadError, match=r"cube\.stl: CoACD did not finish .* 1 s limit"):
        load_mesh_object(
            tmp_path / "cube.stl", MeshOptions(decompose=True, decompose_timeout_s=1.0)
        )
    assert time.perf_counter() - t0 < 10.0


@needs_coacd
def test_a_failing_coacd_child_is_a_named_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(
        decomposition,
        "worker_command",
        lambda src, dst: [sys.executable, "-c", "raise SystemExit('out of memory')"],
    )
    box().export(tmp_path / "cube.stl")
    with pytest.raises(MeshLoadError, match=r"cube\.stl: CoACD failed .*out of memory"):
        load_mesh_object(tmp_path / "cube.stl", MeshOptions(decompose=True))


# --------------------------------------------------------------- the decomposition cache
def _l_mesh(scale: float = 1.0) -> trimesh.Trimesh:
    """A closed non-convex L-shaped prism, 10 x 10 x 4 cm (CoACD splits it in two or more)."""
    outline = np.array([(0, 0), (0.1, 0), (0.1, 0.03), (0.03, 0.03), (0.03, 0.1), (0, 0.1)])
    n = len(outline)
    verts = np.vstack([np.c_[outline, np.zeros(n)], np.c_[outline, np.full(n, 0.04)]]) * scale
    top = [(n, n + i, n + i + 1) for i in range(1, n - 1)]  # a fan from corner 0 (it sees all)
    bottom = [(0, i + 1, i) for i in range(1, n - 1)]
    sides = []
    for i in range(n):
        j = (i + 1) % n
        sides += [(i, j, n + j), (i, n + j, n + i)]
    return trimesh.Trimesh(verts, np.array(top + bottom + sides), process=False)


class CountingCoacd:
    """Wraps the real child-process run, counting calls."""

    def __init__(self) -> None:
        self.calls = 0
        self.real = decomposition.run_coacd_subprocess

    def __call__(self, *args, **kwargs):
        self.calls += 1
        return self.real(*args, **kwargs)


@needs_coacd
def test_second_load_reads_the_cache_and_a_changed_file_invalidates_it(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture,
    private_cache: Path,
) -> None:
    counter = CountingCoacd()
    monkeypatch.setattr(decomposition, "run_coacd_subprocess", counter)
    path = tmp_path / "ell.obj"
    _l_mesh().export(path)
    opts = MeshOptions(decompose=True, max_parts=4)

    first = load_mesh_object(path, opts)
    assert counter.calls == 1 and len(first.geoms) >= 2
    assert "decomposing ell.obj with CoACD (first time" in capsys.readouterr().err
    assert len(list((private_cache / "coacd").glob("*.npz"))) == 1

    second = load_mesh_object(path, opts)
    assert counter.calls == 1  # CoACD not run again
    assert "decomposing" not in capsys.readouterr().err
    assert len(second.geoms) == len(first.geoms)
    for g, h in zip(first.geoms, second.geoms, strict=True):
        np.testing.assert_array_equal(g.vertices, h.vertices)

    load_mesh_object(path, MeshOptions(decompose=True, max_parts=4, concavity=0.1))
    assert counter.calls == 2  # other parameters, other entry

    _l_mesh(scale=1.2).export(path)  # the same file name, other content
    third = load_mesh_object(path, opts)
    assert counter.calls == 3
    assert max(np.abs(g.vertices).max() for g in third.geoms) > 1.1 * max(
        np.abs(g.vertices).max() for g in first.geoms
    )


@needs_coacd
def test_a_corrupt_cache_entry_is_computed_again(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, private_cache: Path
) -> None:
    counter = CountingCoacd()
    monkeypatch.setattr(decomposition, "run_coacd_subprocess", counter)
    box().export(tmp_path / "cube.stl")
    opts = MeshOptions(decompose=True, max_parts=2)
    load_mesh_object(tmp_path / "cube.stl", opts)
    (entry,) = (private_cache / "coacd").glob("*.npz")
    entry.write_bytes(b"truncated")
    obj = load_mesh_object(tmp_path / "cube.stl", opts)
    assert counter.calls == 2 and len(obj.geoms) >= 1
    assert entry.stat().st_size > 100  # rewritten whole (no leftover temporary files)
    assert [p.name for p in (private_cache / "coacd").iterdir()] == [entry.name]


@needs_coacd
def test_an_unwritable_cache_only_warns(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("a file where the cache folder would be")
    monkeypatch.setenv("SHAPEGRASP_CACHE", str(blocker))
    box().export(tmp_path / "cube.stl")
    with pytest.warns(UserWarning, match="cannot cache"):
        obj = load_mesh_object(tmp_path / "cube.stl", MeshOptions(decompose=True, max_parts=2))
    assert obj.mass == pytest.approx(DEFAULT_DENSITY * BOX_SIDE**3, rel=1e-6)


def test_cache_folder_follows_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SHAPEGRASP_CACHE", "/somewhere")
    assert decomposition.cache_dir() == Path("/somewhere/coacd")
    monkeypatch.delenv("SHAPEGRASP_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", "/xdg")
    assert decomposition.cache_dir() == Path("/xdg/shapegrasp/coacd")
