"""Organized point cloud, per-pixel surface normals and surface variation ("curvature").

Box-filtered covariances (integral-image style, ``scipy.ndimage.uniform_filter`` with
validity weights) give every pixel the 3x3 covariance of the valid points in its window; the
eigenvector of the smallest eigenvalue is the normal, ``lambda_min / trace`` the surface
variation (Pauly et al. 2002), which the paper calls curvature. Eigenvalues come from the
closed-form trigonometric solution for symmetric 3x3 matrices, vectorized over the image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shapegrasp_env.perception import jit
from shapegrasp_env.perception.camera import CameraIntrinsics
from shapegrasp_env.perception.vec import cross

# pixels per run of the per-pixel stage: short runs keep its ~20 float32 temporaries near the
# CPU cache (at 640x480 ~25 % faster than one run; no difference at 320x240)
_RUN_PX = 32768
# padded pixels per strip of the box sums (the strip's sums stay in the CPU cache)
_BOX_STRIP_PX = 32768
_PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))  # second-moment channels


@dataclass(frozen=True)
class SurfaceImage:
    """Per-pixel geometry of one frame, camera frame (OpenCV)."""

    points: np.ndarray  # (H, W, 3) float64, zeros where invalid
    valid: np.ndarray  # (H, W) bool: a depth reading in range
    normals: np.ndarray  # (H, W, 3) unit, facing the camera; zeros where not estimated
    curvature: np.ndarray  # (H, W) surface variation in [0, 1/3]; inf where not estimated
    has_normal: np.ndarray  # (H, W) bool


def point_image(depth: np.ndarray, intrinsics: CameraIntrinsics, min_depth: float,
                max_depth: float) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) float32 camera-frame points of a z-depth image and the (H, W) validity mask."""
    z = np.asarray(depth, dtype=np.float32)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(z) & (z > min_depth) & (z < max_depth)
    z = np.where(valid, z, np.float32(0.0))
    u = ((np.arange(intrinsics.width) - intrinsics.cx) / intrinsics.fx).astype(np.float32)
    v = ((np.arange(intrinsics.height) - intrinsics.cy) / intrinsics.fy).astype(np.float32)
    points = np.empty(z.shape + (3,), dtype=np.float32)
    points[..., 0] = z * u[None, :]
    points[..., 1] = z * v[:, None]
    points[..., 2] = z
    return points, valid


def _window_sums(a: np.ndarray, n: int, step: int, length: int) -> np.ndarray:
    """``out[p] = a[p] + a[p + step] + ... + a[p + (n - 1) step]`` for ``p < length`` of a
    1-D array.

    On a flattened C-ordered image, ``step`` = its width sums down the columns and
    ``step`` = 1 along the rows (where the last ``n - 1`` sums of each row reach into the
    next: callers drop those). Contiguous 1-D slices run ~4x faster than the column-offset
    2-D views a row sum would otherwise take. Doubling: sums of 1, 2, 4, ... entries each
    from the previous by one shifted add, then the binary digits of ``n`` combined:
    log2(n) + popcount(n) adds instead of n - 1.
    """
    blocks = [a]
    width = 1
    while width * 2 <= n:
        b = blocks[-1]
        shift = width * step
        blocks.append(b[:len(b) - shift] + b[shift:])
        width *= 2
    pieces = []
    offset = 0
    for level in range(len(blocks) - 1, -1, -1):
        if n & (1 << level):
            pieces.append(blocks[level][offset * step:offset * step + length])
            offset += 1 << level
    if len(pieces) == 1:
        return pieces[0].copy()
    out = pieces[0] + pieces[1]
    for piece in pieces[2:]:
        out += piece
    return out


def box_mean(channels: np.ndarray, window_px: int) -> np.ndarray:
    """Mean over a ``window_px`` square of every (C, H, W) channel, zeros outside the image.

    Separable window sums by doubling (see ``_window_sums``), one channel at a time so that
    the temporaries stay in the CPU cache; faster than ``scipy.ndimage.uniform_filter``,
    whose pass along the rows is strided.
    """
    c, h, w = channels.shape
    k = window_px // 2
    padded = np.zeros((h + 2 * k, w + 2 * k), dtype=channels.dtype)
    out = np.empty_like(channels)
    for i in range(c):
        padded[k:k + h, k:k + w] = channels[i]
        _padded_box_mean(padded, window_px, out[i])
    return out


def _padded_box_mean(padded: np.ndarray, window_px: int, out: np.ndarray) -> None:
    """``out`` (H, W) = the ``window_px`` box means of an image zero-padded by half a window
    (``padded``: (H + window_px - 1, W + window_px - 1), C-contiguous)."""
    h, w = out.shape
    wp = padded.shape[1]
    scale = np.float32(1.0 / (window_px * window_px))
    strip = max(1, _BOX_STRIP_PX // wp)  # output rows per strip (each strip fits the cache)
    for r0 in range(0, h, strip):
        r1 = min(r0 + strip, h)
        n = r1 - r0
        src = padded[r0:r1 + window_px - 1].reshape(-1)
        down = _window_sums(src, window_px, wp, n * wp)  # (n, wp) column sums
        box = _window_sums(down, window_px, 1, n * wp - window_px + 1)
        # row r's first w sums start at r * wp: all within row r (w + window_px - 1 = wp)
        rows = np.lib.stride_tricks.as_strided(box, (n, w), (wp * box.itemsize, box.itemsize))
        np.multiply(rows, scale, out=out[r0:r1])


def symmetric_eig_min(a00, a01, a02, a11, a12, a22):
    """Smallest eigenvalue, its unit eigenvector and the trace of stacks of symmetric 3x3.

    Closed form (Smith 1961): eigenvalues from the trigonometric solution of the
    characteristic cubic; the eigenvector as the largest cross product of two rows of
    ``A - lambda I``.
    """
    trace = a00 + a11 + a22
    q = trace / 3.0
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1
    p = np.sqrt(np.maximum(p2, 0.0) / 6.0)
    p_safe = np.where(p > 1e-30, p, 1.0)
    det_b = (b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
             + a02 * (a01 * a12 - b11 * a02))
    r = np.clip(det_b / (2.0 * p_safe**3), -1.0, 1.0)
    phi = np.arccos(r) / 3.0
    lam_min = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    lam_min = np.where(p > 1e-30, lam_min, q)
    # rows of A - lam I
    r0 = np.stack([a00 - lam_min, a01, a02], axis=-1)
    r1 = np.stack([a01, a11 - lam_min, a12], axis=-1)
    r2 = np.stack([a02, a12, a22 - lam_min], axis=-1)
    c01 = cross(r0, r1)
    c02 = cross(r0, r2)
    c12 = cross(r1, r2)
    n01 = np.einsum("...i,...i->...", c01, c01)
    n02 = np.einsum("...i,...i->...", c02, c02)
    n12 = np.einsum("...i,...i->...", c12, c12)
    best = np.where((n01 >= n02) & (n01 >= n12), 0, np.where(n02 >= n12, 1, 2))
    vec = np.where((best == 0)[..., None], c01, np.where((best == 1)[..., None], c02, c12))
    norm = np.sqrt(np.maximum(np.maximum(n01, n02), n12))
    vec = vec / np.where(norm > 0, norm, 1.0)[..., None]
    return np.maximum(lam_min, 0.0), vec, trace


def _moments(points: np.ndarray, valid: np.ndarray, ref: np.ndarray,
             window_px: int) -> np.ndarray:
    """(10, H, W) box means of the channels weight, x, y, z, xx, xy, xz, yy, yz, zz (in that
    order; coordinates relative to ``ref``), each channel written straight into the
    zero-padded buffer the box sums read."""
    h, w = valid.shape
    k = window_px // 2
    weight = valid.astype(np.float32)
    centred = [(points[..., i] - ref[i]) * weight for i in range(3)]
    padded = np.zeros((h + 2 * k, w + 2 * k), dtype=np.float32)
    core = padded[k:k + h, k:k + w]
    ch = np.empty((10, h, w), dtype=np.float32)
    for c, channel in enumerate([weight, *centred]):
        core[...] = channel
        _padded_box_mean(padded, window_px, ch[c])
    for c, (i, j) in enumerate(_PAIRS):
        np.multiply(centred[i], centred[j], out=core)
        _padded_box_mean(padded, window_px, ch[4 + c])
    return ch


def estimate_surface(points: np.ndarray, valid: np.ndarray, window_px: int,
                     min_valid_fraction: float) -> SurfaceImage:
    """Normals and surface variation of every pixel from its ``window_px`` box of points.

    The normal is the cross product of the image-axis tangents of the box-mean surface
    (window means half a window left/right and up/down), which on a locally smooth surface
    is the least-squares normal at a fraction of the cost of an eigen decomposition; the
    surface variation is the variance along that normal over the covariance trace (equal
    to ``lambda_min / trace`` when the normal is the smallest eigenvector, an upper bound
    otherwise). ``symmetric_eig_min`` gives the exact eigen solution when needed.
    """
    h, w = valid.shape
    k = window_px // 2
    # centre coordinates on a coarse mean: keeps E[xx] - E[x]^2 well conditioned in float32
    sub = points[::8, ::8][valid[::8, ::8]]
    ref = sub.mean(axis=0) if len(sub) else np.zeros(3, np.float32)
    ch = _moments(points, valid, ref, window_px)
    if jit.ENABLED:  # the per-pixel stage below, compiled (see perception.jit)
        return _surface_jit(ch, points, valid, k, min_valid_fraction)
    # everything below on the interior rows k .. h - k, as contiguous runs of flat pixels
    # (contiguous 1-D operations are several times faster than on 2-D views); the k columns
    # at either end of each row are outside the interior: computed, then masked
    inv_full = (np.float32(1.0) / np.where(ch[0] > 0, ch[0], np.float32(1.0))).reshape(-1)
    flat = ch.reshape(10, -1)
    m = [flat[1 + i] * inv_full for i in range(3)]
    flat_points = points.reshape(-1, 3)
    flat_valid = valid.reshape(-1)
    interior_cols = np.zeros(w, dtype=bool)
    interior_cols[k:w - k] = True
    interior = np.tile(interior_cols, h)
    has = np.zeros(h * w, dtype=bool)
    curvature = np.full(h * w, np.inf, dtype=np.float32)
    normal = np.zeros((h * w, 3), dtype=np.float32)
    for lo in range(k * w, (h - k) * w, _RUN_PX):
        hi = min(lo + _RUN_PX, (h - k) * w)
        run = slice(lo, hi)
        sw = flat[0, run]
        inv = inv_full[run]
        tu = [mi[lo + k:hi + k] - mi[lo - k:hi - k] for mi in m]
        tv = [mi[lo + k * w:hi + k * w] - mi[lo - k * w:hi - k * w] for mi in m]
        nx = tu[1] * tv[2] - tu[2] * tv[1]
        ny = tu[2] * tv[0] - tu[0] * tv[2]
        nz = tu[0] * tv[1] - tu[1] * tv[0]
        norm = np.sqrt(nx * nx + ny * ny + nz * nz)
        p_in = flat_points[run]
        # unit length, facing the camera (origin): n . p < 0
        scale = np.where(nx * p_in[:, 0] + ny * p_in[:, 1] + nz * p_in[:, 2] > 0,
                         np.float32(-1.0), np.float32(1.0)) / np.where(norm > 0, norm, 1.0)
        nx, ny, nz = nx * scale, ny * scale, nz * scale
        mi = [x[run] for x in m]
        var = {}
        for c, (i, j) in enumerate(_PAIRS):
            var[i, j] = flat[4 + c, run] * inv - mi[i] * mi[j]
        trace = var[0, 0] + var[1, 1] + var[2, 2]
        along = (nx * nx * var[0, 0] + ny * ny * var[1, 1] + nz * nz * var[2, 2]
                 + 2.0 * (nx * ny * var[0, 1] + nx * nz * var[0, 2] + ny * nz * var[1, 2]))
        has_in = (flat_valid[run] & (sw >= min_valid_fraction) & (trace > 1e-12) & (norm > 0)
                  & interior[run])
        has[run] = has_in
        with np.errstate(divide="ignore", invalid="ignore"):
            curvature[run] = np.where(has_in, np.maximum(along, 0.0) / trace, np.inf)
        normal[run, 0] = nx * has_in
        normal[run, 1] = ny * has_in
        normal[run, 2] = nz * has_in
    has, curvature, normal = has.reshape(h, w), curvature.reshape(h, w), normal.reshape(h, w, 3)
    return SurfaceImage(points=points, valid=valid, normals=normal, curvature=curvature,
                        has_normal=has)


def _surface_jit(ch: np.ndarray, points: np.ndarray, valid: np.ndarray, k: int,
                 min_valid_fraction: float) -> SurfaceImage:
    """``estimate_surface``'s per-pixel stage by the compiled kernel: the same operations in
    the same order."""
    h, w = valid.shape
    flat_points = np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 3)
    flat_valid = np.ascontiguousarray(valid, dtype=bool).reshape(-1)
    has = np.zeros(h * w, dtype=bool)
    curvature = np.full(h * w, np.inf, dtype=np.float32)
    normal = np.zeros((h * w, 3), dtype=np.float32)
    # numpy compares a float32 array with a Python float in float32
    jit.surface_normals(ch.reshape(10, -1), flat_points, flat_valid, h, w, k,
                        np.float32(min_valid_fraction), has, curvature, normal)
    return SurfaceImage(points=points, valid=valid, normals=normal.reshape(h, w, 3),
                        curvature=curvature.reshape(h, w), has_normal=has.reshape(h, w))
