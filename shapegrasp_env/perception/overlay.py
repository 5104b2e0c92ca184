"""A detection drawn over its depth image, in the style of the paper's Fig. 2 and Fig. 9.

The depth image in grey (with a colour bar), the segments of the soup's first segmentation
in colours (Fig. 2, centre), the outline of every drawn pre-grasp's fitted primitive and its
approach as an arrow ending at the palm, numbered by rank (1 = best), coloured by strategy.
matplotlib is imported only here, when a picture is asked for.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shapegrasp_env.perception.camera import CameraIntrinsics
from shapegrasp_env.perception.pipeline import Detection
from shapegrasp_env.perception.pregrasp import PreGrasp

STRATEGY_COLOURS = {"sphere": "tab:blue", "cylinder": "tab:red", "box": "tab:green",
                    "disk": "tab:purple", "centroid": "gold"}
ARROW_LENGTH_M = 0.08  # the drawn approach: this far back along the approach to the palm
MAX_DRAWN = 8  # pre-grasps drawn (the best ones); pregrasps.json holds all of them
_CIRCLE = np.linspace(0.0, 2.0 * np.pi, 49)


def segment_labels(detection: Detection, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) int image: 0 = no segment, k = the k-th segment of the first threshold set
    (one flood-fill segmentation: its segments do not overlap)."""
    labels = np.zeros(shape[0] * shape[1], dtype=np.int32)
    first = [s for s in detection.segments if s.threshold_set == 0]
    for k, seg in enumerate(sorted(first, key=lambda s: -len(s.pixels)), start=1):
        labels[seg.pixels] = k
    return labels.reshape(shape)


def _unit_perpendiculars(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v = v / np.linalg.norm(v)
    a = np.cross(v, [1.0, 0.0, 0.0] if abs(v[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    return a, np.cross(v, a)


def _circle(center: np.ndarray, normal: np.ndarray, radius: float) -> np.ndarray:
    a, b = _unit_perpendiculars(normal)
    return center + radius * (np.cos(_CIRCLE)[:, None] * a + np.sin(_CIRCLE)[:, None] * b)


def primitive_outline(primitive, camera_T_world: np.ndarray) -> list[np.ndarray]:
    """Camera-frame 3-D polylines that outline a world-frame primitive as the camera sees
    it: the silhouette circle of a sphere, the end circles and side lines of a cylinder, the
    face rectangle of a box, the rim of a disk. Empty for other kinds."""
    p = primitive.transformed(camera_T_world)
    kind = p.kind
    if kind == "sphere":
        return [_circle(p.center, p.center, p.radius)]  # the rim seen along the view ray
    if kind == "cylinder":
        half = 0.5 * p.height * p.axis
        ends = [_circle(p.center + s * half, p.axis, p.radius) for s in (1.0, -1.0)]
        side = np.cross(p.axis, p.center)
        if np.linalg.norm(side) < 1e-9:
            return ends
        side = p.radius * side / np.linalg.norm(side)
        lines = [np.stack([p.center + s * side + half, p.center + s * side - half])
                 for s in (1.0, -1.0)]
        return ends + lines
    if kind == "box":
        e1 = 0.5 * p.size[0] * p.rotation[:, 0]
        e2 = 0.5 * p.size[1] * p.rotation[:, 1]
        corners = [p.center + a * e1 + b * e2 for a, b in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
        return [np.stack([*corners, corners[0]])]
    if kind == "disk":
        return [_circle(p.center, p.normal, p.radius)]
    return []


def project(points: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    """(n, 2) pixel coordinates (u, v) of (n, 3) camera-frame points; NaN behind the camera."""
    pts = np.asarray(points, dtype=np.float64)
    z = pts[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = intrinsics.fx * pts[:, 0] / z + intrinsics.cx
        v = intrinsics.fy * pts[:, 1] / z + intrinsics.cy
    behind = z <= 1e-6
    u[behind] = np.nan
    v[behind] = np.nan
    return np.stack([u, v], axis=1)


def _label(rank: int, pg: PreGrasp) -> str:
    prim = pg.primitive
    size = ""
    if hasattr(prim, "radius"):
        size = f", r {100 * prim.radius:.1f} cm"
    elif getattr(prim, "kind", "") == "box":
        size = f", {100 * prim.size[0]:.1f} x {100 * prim.size[1]:.1f} cm"
    return f"{rank} {pg.strategy} {pg.score:.2f}{size}"


def _inside(head: np.ndarray, tail: np.ndarray, w: int, h: int) -> np.ndarray:
    """``tail`` moved toward ``head`` until it lies in the image (a margin of 6 px), so the
    arrow's numbered tail is not cut off; unchanged when the head itself is outside."""
    margin = 6.0
    for t in np.linspace(1.0, 0.0, 21):
        p = head + t * (tail - head)
        if margin <= p[0] <= w - margin and margin <= p[1] <= h - margin:
            return p
    return tail


def draw_overlay(depth: np.ndarray, intrinsics: CameraIntrinsics, world_T_camera: np.ndarray,
                 detection: Detection, path: str | Path, title: str | None = None,
                 max_drawn: int = MAX_DRAWN) -> Path:
    """Write the overlay PNG of ``detection`` on ``depth`` (metres, 0 = no reading)."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    h, w = depth.shape
    camera_T_world = np.linalg.inv(np.asarray(world_T_camera, dtype=np.float64))
    valid = np.isfinite(depth) & (depth > 0)
    shown = np.ma.masked_where(~valid, depth)
    lo, hi = (np.percentile(depth[valid], (1, 99)) if valid.any() else (0.0, 1.0))
    fig = Figure(figsize=(8.0, 8.0 * h / w * 0.82 + 0.6), dpi=100)
    ax = fig.add_subplot(1, 1, 1)
    grey = colormaps["gray_r"].with_extremes(bad="black")  # no reading: black
    image = ax.imshow(shown, cmap=grey, vmin=lo, vmax=max(hi, lo + 1e-3), interpolation="nearest")
    fig.colorbar(image, ax=ax, fraction=0.04, pad=0.02, label="depth (m)")

    labels = segment_labels(detection, (h, w))
    if labels.any():
        palette = colormaps["tab20"](np.arange(20) % 20)
        rgba = np.zeros((h, w, 4))
        on = labels > 0
        rgba[on] = palette[(labels[on] - 1) % 20]
        rgba[on, 3] = 0.45
        ax.imshow(rgba, interpolation="nearest")

    drawn = detection.pregrasps[:max_drawn]
    outlined: set[int] = set()
    tails: list[tuple[np.ndarray, list[str], str]] = []  # twins share one numbered tail
    for rank, pg in enumerate(drawn, start=1):
        colour = STRATEGY_COLOURS.get(pg.strategy, "white")
        if id(pg.primitive) not in outlined:
            outlined.add(id(pg.primitive))
            for line in primitive_outline(pg.primitive, camera_T_world):
                uv = project(line, intrinsics)
                ax.plot(uv[:, 0], uv[:, 1], "-", color=colour, lw=1.0 + 1.5 * pg.score)
        palm = np.asarray(pg.pose[:3, 3])
        tail = palm - ARROW_LENGTH_M * np.asarray(pg.pose[:3, 2])
        uv = project((camera_T_world[:3, :3] @ np.stack([tail, palm]).T).T
                     + camera_T_world[:3, 3], intrinsics)
        if not np.all(np.isfinite(uv)):
            continue
        uv[0] = _inside(uv[1], uv[0], w, h)
        ax.annotate("", xy=uv[1], xytext=uv[0],
                    arrowprops=dict(arrowstyle="-|>", color=colour, lw=2, mutation_scale=14))
        ax.plot([], [], "-", color=colour, lw=2, label=_label(rank, pg))
        for tail_uv, ranks, _ in tails:
            if np.linalg.norm(tail_uv - uv[0]) < 4.0:
                ranks.append(str(rank))
                break
        else:
            tails.append((uv[0], [str(rank)], colour))
    for tail_uv, ranks, colour in tails:
        ax.text(tail_uv[0], tail_uv[1], ",".join(ranks), color="white", fontsize=7,
                ha="center", va="center", bbox=dict(boxstyle="round,pad=0.2", fc=colour,
                                                    ec="none"))
    if drawn:
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.01), ncol=2,
                  frameon=False)  # below the image: it hides nothing
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_xticks([])
    ax.set_yticks([])
    n = len(detection.pregrasps)
    ax.set_title(title or f"{n} pre-grasp{'s' * (n != 1)} ({len(drawn)} drawn), "
                 f"{int(labels.max())} segments of the first segmentation", fontsize=9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    return path
