"""Mesh decimation by vertex clustering, for user meshes over the loader's triangle limit.

    python -m shapegrasp_env.sim.decimate IN OUT --faces N

reads ``IN`` (.obj/.stl), writes ``OUT`` (.obj/.stl) with at most ``N`` triangles. The space
is cut into cubic cells; the vertices in one cell merge into their mean, triangles whose
corners fall into fewer than three cells vanish. The cell size is the smallest (found by
bisection) that leaves at most ``N`` triangles, so the shape changes by less than a cell: the
bounding box and the volume stay close (an ellipsoid of 200k triangles at 20k keeps both
within 1 %). Winding is kept. The result may have small non-manifold spots where a thin part
collapsed; that does not matter to the simulation, which uses the mesh's convex hull or a
CoACD decomposition of it (docs/objects.md). No dependency beyond numpy and trimesh.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

_BISECTIONS = 40  # most cell-size bisections
_CLOSE_ENOUGH = 0.97  # stop once at least this share of the allowed triangles is kept


def cluster(vertices: np.ndarray, faces: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """The mesh with the vertices of each ``cell``-sized cube merged into their mean."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    keys = np.floor((v - v.min(axis=0)) / cell).astype(np.int64)
    _, label, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    label = label.ravel()
    merged = np.zeros((len(counts), 3))
    np.add.at(merged, label, v)
    merged /= counts[:, None]
    nf = label[f]
    keep = (nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 0] != nf[:, 2])
    nf = nf[keep]
    # the same triangle twice (either winding) after merging: keep its first copy
    _, first = np.unique(np.sort(nf, axis=1), axis=0, return_index=True)
    nf = nf[np.sort(first)]
    used = np.unique(nf)
    remap = np.full(len(merged), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return merged[used], remap[nf]


def decimate(
    vertices: np.ndarray, faces: np.ndarray, max_faces: int
) -> tuple[np.ndarray, np.ndarray]:
    """The mesh with at most ``max_faces`` triangles (itself if it has no more already)."""
    if max_faces < 4:
        raise ValueError(f"max_faces must be at least 4 (a tetrahedron), got {max_faces}")
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if len(f) <= max_faces:
        return v, f
    span = float((v.max(axis=0) - v.min(axis=0)).max())
    if not span > 0:
        raise ValueError("the mesh spans no space (all vertices at one point)")
    lo, hi = 0.0, span  # one cell over the whole mesh leaves no triangle
    best = None
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        cv, cf = cluster(v, f, mid)
        if len(cf) <= max_faces:
            hi = mid
            if len(cf) >= 4:
                best = (cv, cf)
            if len(cf) >= _CLOSE_ENOUGH * max_faces:
                break
        else:
            lo = mid
    if best is None:
        raise ValueError(f"cannot decimate to {max_faces} triangles without losing the shape")
    return best


def main(argv: list[str] | None = None) -> int:
    """CLI: exit status 0, or 2 with a one-line message on bad input."""
    parser = argparse.ArgumentParser(
        prog="python -m shapegrasp_env.sim.decimate",
        description="Decimate a mesh (.obj/.stl) to at most --faces triangles.",
    )
    parser.add_argument("input", type=Path)
    parser.add_argument("output", type=Path)
    parser.add_argument("--faces", type=int, required=True, help="most triangles kept (>= 4)")
    args = parser.parse_args(argv)
    try:
        before, after = decimate_file(args.input, args.output, args.faces)
    except (OSError, ValueError) as exc:
        print(f"decimate: {exc}", file=sys.stderr)
        return 2
    print(f"{args.input}: {before} -> {after} triangles, written to {args.output}")
    return 0


def decimate_file(src: Path, dst: Path, max_faces: int) -> tuple[int, int]:
    """Decimate the mesh file ``src`` into ``dst``; returns the triangle counts before/after."""
    import trimesh

    if dst.suffix.lower() not in (".obj", ".stl"):
        raise ValueError(f"{dst}: the output must be a .obj or .stl file")
    if not src.is_file():
        raise FileNotFoundError(f"{src}: no such file")
    try:
        mesh = trimesh.load(src, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for malformed files
        raise ValueError(f"{src}: cannot be read as a mesh: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{src}: contains no triangles")
    if not np.isfinite(mesh.vertices).all():
        raise ValueError(f"{src}: has vertices with NaN or inf coordinates")
    mesh.merge_vertices()  # STL repeats every corner: join them so clusters see neighbours
    v, f = decimate(mesh.vertices, mesh.faces, max_faces)
    trimesh.Trimesh(v, f, process=False).export(dst)
    return len(mesh.faces), len(f)


if __name__ == "__main__":
    sys.exit(main())
