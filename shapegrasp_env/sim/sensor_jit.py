"""Optional compiled kernels (numba) for the depth sensor's per-pixel passes.

Each kernel computes what the numpy code it replaces computes, operation for operation in
float32 and in the same order (no fast-math: nothing is fused or reassociated), so frames are
bit-identical with and without numba (``tests/test_sensor.py`` checks it); one pass per pixel
instead of a dozen image-sized numpy passes, vectorized by LLVM where the loop allows
(``compile_if_available``'s numpy error model: no division check per pixel). Compiled on first
use and cached on disk (``cache=True``). Without numba, or with ``SHAPEGRASP_JIT=0`` in the
environment, the numpy code runs (the same switch as ``perception/jit.py``).
"""

from __future__ import annotations

import numpy as np

from shapegrasp_env.perception.jit import AVAILABLE, ENABLED, compile_if_available

__all__ = ["AVAILABLE", "ENABLED"]


@compile_if_available
def interpolate_planes(inv, bi, bj, wv0, wv1, wu0, wu1, plane, c00, rinv, far, depth, cos, rows):
    """``CoarseGrid``'s interpolation: per pixel, inverse depth bilinear in the grid (first
    along the rows, then down), z = 1 / that (0 where it is not > 0 or z > ``far``, float32),
    |cos incidence| = plane[cell] * (1 / z) * rinv. ``depth`` and ``cos`` (flat float32) are
    written; ``rows`` (grid rows x width, float32) is scratch: each grid row's interpolation
    along u is done once, not once per pixel row it serves."""
    height, width = bi.shape[0], bj.shape[0]
    for i in range(inv.shape[0]):
        for u in range(width):
            j = bj[u]
            rows[i, u] = inv[i, j] * wu0[u] + inv[i, j + 1] * wu1[u]
    for v in range(height):
        i = bi[v]
        a, b = wv0[v], wv1[v]
        top, bottom = rows[i], rows[i + 1]
        for u in range(width):
            full = top[u] * a + bottom[u] * b
            k = v * width + u
            z = np.float32(1.0) / full if full > 0 else np.float32(0.0)
            depth[k] = z if z <= far else np.float32(0.0)
            c = plane[c00[k]]
            c *= full
            c *= rinv[k]
            cos[k] = c


@compile_if_available
def projector_shadow(z, fb, reverse, shadow):
    """``noise.projector_shadow``: ``shadow[v, u]`` iff ``z[v, u] > 0`` and some pixel right
    of it in the row (left of it if ``reverse``: the row mirrored) has a projector column
    ``u' - fb / z'`` at or left of its own; a running minimum per row, from the far end.
    ``fb`` is float32; ``shadow`` is written."""
    height, width = z.shape
    for v in range(height):
        ahead = np.float32(np.inf)  # min of the projector columns further along the row
        for step in range(width):
            col = width - 1 - step  # column in the (mirrored) row
            u = step if reverse else col
            here = z[v, u]
            if here > 0:
                proj = np.float32(col) - fb / here
                shadow[v, u] = proj >= ahead
                if proj < ahead:
                    ahead = proj
            else:
                shadow[v, u] = False


@compile_if_available
def edge_band(z, threshold, band):
    """``noise.edge_band``: pixels with a neighbour (4-connected) whose depth differs by more
    than ``threshold`` (float32). ``band`` (bool, same shape) is written."""
    height, width = z.shape
    for v in range(height):
        for u in range(width):
            band[v, u] = False
    for v in range(height):
        for u in range(width - 1):
            d = z[v, u + 1] - z[v, u]
            if abs(d) > threshold:
                band[v, u] = True
                band[v, u + 1] = True
    for v in range(height - 1):
        for u in range(width):
            d = z[v + 1, u] - z[v, u]
            if abs(d) > threshold:
                band[v, u] = True
                band[v + 1, u] = True


@compile_if_available
def axial_quantize(z, theta, normals, consts, levels, zq, risky):
    """``DepthNoise.apply``'s dense stage: per pixel the axial sigma (``noise.axial_sigma``)
    times the normal draw added to z, floored at 1 mm, quantized to the disparity levels
    (``levels`` > 0; 0: no quantization), 0 where that reading is not kept (no hit, out of
    range), and the mask ``risky`` (kept and past the grazing start angle). ``consts``
    (float32): sigma_base, sigma_quad, z0, sigma_angle, min_range, max_range, grazing_start.
    Writes zq and risky."""
    base, quad, z0, angle_c = consts[0], consts[1], consts[2], consts[3]
    near, far, grazing = consts[4], consts[5], consts[6]
    top = np.float32(np.pi / 2 - 1e-3)
    half_pi = np.float32(np.pi / 2)
    floor, one = np.float32(1e-3), np.float32(1.0)
    for k in range(z.shape[0]):
        valid = z[k] > 0
        zs = z[k] if valid else one
        th = theta[k]
        ang = th if th < top else top  # np.minimum (theta is never NaN here)
        rest = half_pi - ang
        rest = rest * rest
        ang = ang * ang
        rest = rest * np.sqrt(zs)
        ang = ang / rest
        ang = ang * angle_c
        dz = zs - z0
        sigma = dz * quad
        sigma = sigma * dz
        sigma = sigma + base
        sigma = sigma + ang
        zn = sigma * normals[k]
        zn = zn + zs
        if zn < floor:
            zn = floor
        if levels > 0:
            steps = np.rint(levels / zn)
            if steps < one:
                steps = one
            zn = levels / steps
        ok = zn >= near and valid and zn <= far
        zq[k] = zn if ok else np.float32(0.0)
        risky[k] = ok and th > grazing


@compile_if_available
def uniform_cells(g, key, interpolable, uniform):
    """``CoarseGrid._uniform``: cell (i, j) of the (hc, wc) corner grid of geom ids ``g``
    and normal keys ``key`` is uniform iff its four corners hit one geom (or none) with keys
    within 1e-7 of the first corner's, and that geom is ``interpolable`` (or none is hit).
    ``uniform`` (hc - 1, wc - 1, bool) is written."""
    hc, wc = g.shape
    for i in range(hc - 1):
        for j in range(wc - 1):
            g00, k00 = g[i, j], key[i, j]
            same = g00 == g[i, j + 1] and g00 == g[i + 1, j] and g00 == g[i + 1, j + 1]
            flat = (abs(k00 - key[i, j + 1]) < 1e-7 and abs(k00 - key[i + 1, j]) < 1e-7
                    and abs(k00 - key[i + 1, j + 1]) < 1e-7)
            uniform[i, j] = same and flat and (interpolable[g00] if g00 >= 0 else True)


@compile_if_available
def write_cast(pix, dist, dots, rinv, far, depth, cos):
    """``CoarseGrid._write_cast``: for each cast ray i at pixel ``pix[i]``, z = the float32
    ray parameter ``dist[i]`` (as ``np.maximum(z, 0)``: no hit, -1, gives 0), 0 where it
    is > ``far``; |cos incidence| = |float32 ``dots[i]``| * ``rinv[pixel]``. Writes into the
    flat float32 images ``depth`` and ``cos``."""
    zero = np.float32(0.0)
    for i in range(pix.shape[0]):
        k = pix[i]
        z = np.float32(dist[i])
        if not (z >= zero or z != z):  # np.maximum keeps its first argument unless less
            z = zero
        depth[k] = zero if z > far else z
        cos[k] = abs(np.float32(dots[i])) * rinv[k]
