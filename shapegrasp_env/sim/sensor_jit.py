"""Optional compiled kernels (numba) for the depth sensor's per-pixel passes and its
per-frame view culling (``cull_view``, ``fill_silhouette``).

Each kernel computes what the numpy code it replaces computes, operation for operation in
float32 (float64 for the culling) and in the same order (no fast-math: nothing is fused or
reassociated), so frames are bit-identical with and without numba (``tests/test_sensor.py``
checks it; ``cull_view`` explains its two exceptions and how they stay exact). The noise
kernels take the ``np.random.Generator`` and draw numpy's float32 streams from its bit
generator (``standard_normals``; numba's internals, ``DRAWS``: without them the noise runs in
numpy); one pass per pixel
instead of a dozen image-sized numpy passes, vectorized by LLVM where the loop allows
(``compile_if_available``'s numpy error model: no division check per pixel). Compiled on first
use and cached on disk (``cache=True``). Without numba, or with ``SHAPEGRASP_JIT=0`` in the
environment, the numpy code runs (the same switch as ``perception/jit.py``).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from shapegrasp_env.perception.jit import AVAILABLE, ENABLED, compile_if_available

try:  # numba's Generator internals: the raw draws and numpy's ziggurat tables
    from numba.np.random._constants import (
        fi_float,
        ki_float,
        wi_float,
        ziggurat_nor_inv_r_f,
        ziggurat_nor_r_f,
    )
    from numba.np.random.generator_core import next_float, next_uint32
except ImportError:  # no numba, or they moved: ``DepthNoise`` draws through numpy
    DRAWS = False
else:
    DRAWS = True

__all__ = ["AVAILABLE", "DRAWS", "ENABLED"]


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
def cut_shadow(z, fb, reverse):
    """``noise.projector_shadow`` applied in place: the pixels of ``z`` (H, W float32) that
    the projector cannot light are set to 0. A pixel ``z[v, u] > 0`` is shadowed iff some
    pixel right of it in the row (left of it if ``reverse``: the row mirrored) has a projector
    column ``u' - fb / z'`` at or left of its own: a running minimum per row, from the far
    end (``fb`` float32). The scan decides each pixel from the pixels further along its row
    alone and never reads it again, so zeroing it at once changes nothing."""
    height, width = z.shape
    for v in range(height):
        ahead = np.float32(np.inf)
        for step in range(width):
            col = width - 1 - step
            u = step if reverse else col
            here = z[v, u]
            if here > 0:
                proj = np.float32(col) - fb / here
                if proj >= ahead:
                    z[v, u] = np.float32(0.0)
                else:
                    ahead = proj
            # (a shadowed pixel has proj >= ahead: it never lowers the minimum)


@compile_if_available
def _jumps(a, b, threshold, out):
    """``out[u] = |b[u] - a[u]| > threshold`` (uint8: numba's bool arrays do not vectorize)."""
    for u in range(a.shape[0]):
        out[u] = np.uint8(abs(b[u] - a[u]) > threshold)


@compile_if_available
def edge_pixels(z, threshold, cos, band):
    """``np.flatnonzero(noise.edge_band(z, threshold))`` written into ``band`` (int, H * W);
    returns how many. Row by row: the jumps to the right and down (each pair's difference
    taken as numpy takes it, later minus earlier), the band flags, then their indices, 8
    flags (one uint64) at a time, skipping empty words. Also caps the flat float32 ``cos``
    at 1 (``np.minimum``: NaN stays), as ``DepthNoise.apply`` does before its arccos."""
    height, width = z.shape
    side = np.zeros(width + 1, np.uint8)  # side[u + 1]: jump between u and u + 1
    up = np.zeros(width, np.uint8)  # jumps to the row above, and below
    down = np.zeros(width, np.uint8)
    flag = np.zeros((width + 7) // 8 * 8, np.uint8)
    words = flag.view(np.uint64)
    count = 0
    for v in range(height):
        row = z[v]
        _jumps(row[:-1], row[1:], threshold, side[1:width])
        if v + 1 < height:
            _jumps(row, z[v + 1], threshold, down)
        else:
            down[:] = 0
        for u in range(width):
            flag[u] = side[u] | side[u + 1] | up[u] | down[u]
        start = v * width
        for i in range(words.shape[0]):
            if words[i]:
                for u in range(8 * i, min(8 * i + 8, width)):
                    band[count] = start + u
                    count += flag[u]
        up, down = down, up
    one = np.float32(1.0)
    for k in range(cos.shape[0]):
        c = cos[k]
        cos[k] = one if c > one else c
    return count


_INT64_MIN = np.int64(np.iinfo(np.int64).min)


@compile_if_available
def _offset(x):
    """``np.rint(x).astype(np.intp)`` of a float32 (NaN: INT64_MIN, as numpy gives on x86)."""
    r = np.rint(x)
    return np.int64(r) if r == r else _INT64_MIN


@compile_if_available
def _standard_normal(bitgen):
    """One float32 N(0, 1) draw as numpy's ``random_standard_normal_f`` makes it (its
    ziggurat; the wedge test compares in float64, as numpy's C does). numba's own float32
    ``standard_normal`` compares in float32 and so, once in about 2M draws, keeps a draw
    numpy rejects or the other way round: a different stream from there on."""
    while True:
        r = next_uint32(bitgen)
        idx = r & 0xFF
        rabs = (r >> 9) & 0x7FFFFF
        x = np.float32(rabs) * wi_float[idx]
        if (r >> 8) & 0x1:
            x = -x
        if rabs < ki_float[idx]:
            return x
        if idx == 0:  # the tail
            while True:
                xx = -ziggurat_nor_inv_r_f * np.log1p(-next_float(bitgen))
                yy = -np.log1p(-next_float(bitgen))
                if yy + yy > xx * xx:
                    tail = ziggurat_nor_r_f + xx
                    return -tail if (rabs >> 8) & 0x1 else tail
        else:
            wedge = (fi_float[idx - 1] - fi_float[idx]) * next_float(bitgen) + fi_float[idx]
            if wedge < math.exp(-0.5 * np.float64(x) * np.float64(x)):
                return x


@compile_if_available
def standard_normals(g, out):
    """Fills the float32 array ``out`` with N(0, 1) draws from the Generator ``g``: what
    ``g.standard_normal(out.size, dtype=np.float32)`` gives, leaving ``g`` in the same state
    (``tests/test_sensor.py`` checks both)."""
    bitgen = g.bit_generator
    for i in range(out.shape[0]):
        out[i] = _standard_normal(bitgen)


@functools.cache
def draws_match_numpy(n: int = 65_536, seed: int = 20_261_215) -> bool:
    """Whether ``standard_normals`` gives the installed numpy's float32 ``standard_normal``
    stream and state, checked once per process (~1 ms): numba's internals or numpy's
    algorithm may change in a later release, and then ``DepthNoise`` draws through numpy
    rather than give frames that differ from numpy's. ``n`` draws pass the ziggurat's wedge
    and tail branches many times."""
    if not (AVAILABLE and DRAWS):
        return False
    mine, numpys = np.random.default_rng(seed), np.random.default_rng(seed)
    out = np.empty(n, np.float32)
    standard_normals(mine, out)
    want = numpys.standard_normal(n, dtype=np.float32)
    return bool(np.array_equal(out.view(np.uint32), want.view(np.uint32))
                and mine.bit_generator.state == numpys.bit_generator.state)


@compile_if_available
def lateral_shift(band, theta, g, consts, width, height, z, cos, scratch):
    """``DepthNoise.apply``'s lateral noise: each edge pixel ``band[i]`` (flat index, seen at
    incidence ``theta[i]``) takes the depth and cosine of the pixel at its rounded offset of
    N(0, sigma_L) rows and columns, clipped to the image; the 2 * len(band) normals come
    from the Generator ``g`` as from numpy's ``standard_normal((2, len(band)), float32)``
    (row offsets first). Every source is read before any pixel is written. ``consts``
    (float32): sigma_L base, angle coefficient, width scale; ``scratch``: float32 (3, >= 2
    len(band))."""
    nb = band.shape[0]
    draws = scratch[2, : 2 * nb]
    standard_normals(g, draws)
    half_pi, cap = np.float32(np.pi / 2), np.float32(1.5)
    base, angle_c, scale = consts[0], consts[1], consts[2]
    for i in range(nb):
        th = theta[i]
        ratio = th / (half_pi - (cap if th > cap else th))  # np.minimum: NaN stays
        sigma = (base + angle_c * ratio) * scale
        k = band[i]
        v = min(max(k // width + _offset(draws[i] * sigma), 0), height - 1)
        u = min(max(k % width + _offset(draws[nb + i] * sigma), 0), width - 1)
        src = v * width + u
        scratch[0, i] = z[src]
        scratch[1, i] = cos[src]
    for i in range(nb):
        z[band[i]] = scratch[0, i]
        cos[band[i]] = scratch[1, i]


@compile_if_available
def axial_noise(z, theta, g, consts, levels, zq):
    """``DepthNoise.apply``'s dense stage: per pixel the axial sigma (``noise.axial_sigma``)
    times a normal draw added to z, floored at 1 mm, quantized to the disparity levels
    (``levels`` > 0; 0: no quantization), 0 where that reading is not kept (no hit, out of
    range); then the grazing dropouts. From the Generator ``g``, what numpy's code draws:
    one float32 normal per pixel (``standard_normals``), then one float32 uniform per kept
    pixel past the grazing start angle, in pixel order (numpy's ``random(k, float32)``),
    which drops it if below its dropout probability (``noise.grazing_dropout_probability``).
    ``consts`` (float32): sigma_base, sigma_quad, z0, sigma_angle, min_range, max_range,
    grazing_start, grazing_full - grazing_start. Writes zq."""
    n = z.shape[0]
    normals = zq  # drawn into the output, then overwritten pixel by pixel
    standard_normals(g, normals)
    base, quad, z0, angle_c = consts[0], consts[1], consts[2], consts[3]
    near, far, grazing, span = consts[4], consts[5], consts[6], consts[7]
    top = np.float32(np.pi / 2 - 1e-3)
    half_pi = np.float32(np.pi / 2)
    floor, zero, one = np.float32(1e-3), np.float32(0.0), np.float32(1.0)
    risky = 0  # kept pixels past the grazing start
    for k in range(n):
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
        zq[k] = zn if ok else zero
        risky += ok and th > grazing
    if risky == 0:
        return
    bitgen = g.bit_generator
    for k in range(n):  # uniforms drawn in pixel order, as numpy's random(k) gives them
        th = theta[k]
        if zq[k] > zero and th > grazing:  # kept <=> zq > 0 (>= the 1 mm floor)
            prob = (th - grazing) / span
            prob = zero if prob < zero else (one if prob > one else prob)  # np.clip
            if next_float(bitgen) < prob:
                zq[k] = zero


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
def mark_box_corners(uv, bj, bi, uniform):
    """``CoarseGrid._mark_box_corners``: the cells within one cell of the cell holding each
    image point ``uv`` (2, N, float64, finite) are set not uniform; the pixel is the point
    truncated to int (``astype(np.intp)``) and clipped to the image (columns ``bj``, rows
    ``bi``: the cell of each), the cells clipped to the (hc - 1, wc - 1) grid ``uniform``."""
    rows, cols = uniform.shape
    width, height = bj.shape[0], bi.shape[0]
    for k in range(uv.shape[1]):
        cu = bj[min(max(int(uv[0, k]), 0), width - 1)]
        cv = bi[min(max(int(uv[1, k]), 0), height - 1)]
        for dv in range(-1, 2):
            i = min(max(cv + dv, 0), rows - 1)
            for du in range(-1, 2):
                uniform[i, min(max(cu + du, 0), cols - 1)] = False


@compile_if_available
def pixels_to_cast(uniform, tile_pix, need):
    """``tile_pix[~uniform.ravel()].ravel()`` without its -1 entries (the grid pixels), in
    that order, written into ``need``; returns how many."""
    flat = uniform.reshape(-1)
    count = 0
    for t in range(flat.shape[0]):
        if not flat[t]:
            for j in range(tile_pix.shape[1]):
                pix = tile_pix[t, j]
                if pix >= 0:
                    need[count] = pix
                    count += 1
    return count


@compile_if_available
def _dot3(a, b, i):
    """``np.einsum("ij,ij->i", a, b)[i]`` of (n, 3) float64 rows, summed as numpy's einsum
    sums three terms (its two-lane loop: the first and third product, then the second).
    Equal to the einsum bit for bit but for the sign of a NaN (its operands' order differs
    in some of numpy's loops); the callers take the absolute value, which makes that equal
    too (``tests/test_sensor.py`` checks it on random rows, NaN and signed zeros included)."""
    return (a[i, 0] * b[i, 0] + a[i, 2] * b[i, 2]) + a[i, 1] * b[i, 1]


@compile_if_available
def corner_planes(dist, normals, vec, inv, plane):
    """``CoarseGrid._corner_planes``: per grid corner the float32 inverse depth (1 / the
    float64 ray parameter ``dist``, rounded; 0 where it is not > 0) and ``|float32(dist *
    dots)|`` (``dots``: normal . ray, as numpy's einsum gives it: ``_dot3``). Writes ``inv``
    and ``plane``."""
    zero = np.float32(0.0)
    for i in range(dist.shape[0]):
        d = dist[i]
        inv[i] = np.float32(1.0 / d) if d > 0 else zero
        plane[i] = abs(np.float32(d * _dot3(normals, vec, i)))


@compile_if_available
def write_cast(pix, dist, normals, vec, rinv, far, depth, cos):
    """``CoarseGrid._write_cast``: for each cast ray i at pixel ``pix[i]``, z = the float32
    ray parameter ``dist[i]`` (as ``np.maximum(z, 0)``: no hit, -1, gives 0), 0 where it
    is > ``far``; |cos incidence| = |float32 normal . ray| * ``rinv[pixel]`` (the dot
    product as numpy's einsum gives it: ``_dot3``). Writes into the flat float32 images
    ``depth`` and ``cos``."""
    zero = np.float32(0.0)
    for i in range(pix.shape[0]):
        k = pix[i]
        z = np.float32(dist[i])
        if z < zero:  # np.maximum(z, 0): a NaN stays NaN
            z = zero
        depth[k] = zero if z > far else z
        cos[k] = abs(np.float32(_dot3(normals, vec, i))) * rinv[k]


# ``cull_view``'s error bounds: a float64 dot product of three terms computed in another order
# (or fused: numpy's einsum and BLAS use FMA where the CPU has it) differs by a few ulps of
# the sum of the terms' magnitudes; the bounds below allow ``_SLACK`` times that.
_EPS = 2.220446049250313e-16
_SLACK = 1e3
_TRUE, _FALSE, _UNSURE = 1, 0, 2


@compile_if_available
def _compare_lt(x, thr, err):
    """``x < thr`` when ``x`` may be off by ``err``: _TRUE, _FALSE or _UNSURE."""
    if x < thr - err:
        return _TRUE
    if x > thr + err:
        return _FALSE
    return _UNSURE


@compile_if_available
def cull_view(cam, world, p, consts, edges, width_dirs, kind, inradius, geoms, xmat, xpos,
              size, ray_index, planes, groups, rects, sel):
    """``RayModel.view``'s culling of the G candidate geoms in one pass, from their bounding
    boxes' corners in camera (``cam``) and world (``world``) coordinates, (G, 8, 3), as numpy
    computed them. ``consts``: fx, fy, cx, cy, width, height, the four frustum side terms
    (cx + 0.5, width - 0.5 - cx, cy + 0.5, height - 0.5 - cy), min(fx, fy), the guard width
    and the near clip distance; ``kind``: per candidate 1 box, 2 slow (height field, SDF),
    4 mesh; ``geoms`` the candidates' scene ids (into ``xmat``, ``xpos``, ``size``),
    ``ray_index`` their ray-model ids (-1: none), ``planes`` the ray model's planes.

    Writes the ray model's ``groups`` (0 in view, 2 meshes in view, 1 culled), ``sel`` (per
    candidate: 1 a thin rect, 2 a slow rect, 4 a mesh rect; 0 none) and ``rects`` (G, 4) (u0,
    u1, v0, v1). Returns (ok, box corners (2, N), whether a mesh is within the clip distance).

    Everything read off ``cam`` is computed as the numpy code computes it (the same float64
    operations in the same order), so bounds, rects and box corners are bit-identical. Two
    decisions come from dot products numpy leaves to einsum/BLAS, whose order (and FMA use)
    depends on the CPU: a box's minimal image width (against the guard width) and whether a
    geom hides behind a box face. Each such comparison carries an error bound; where it
    cannot decide, ``ok`` is False and nothing else returned counts (the caller runs the numpy
    code). Also False for a non-finite corner."""
    fx, fy, cx, cy = consts[0], consts[1], consts[2], consts[3]
    width, height = consts[4], consts[5]
    side_l, side_r, side_t, side_b = consts[6], consts[7], consts[8], consts[9]
    min_f, guard, near_clip = consts[10], consts[11], consts[12]
    G = cam.shape[0]
    n_dir = width_dirs.shape[1]
    inf = np.inf
    empty = np.empty((2, 0))
    for g in range(G):
        for k in range(8):
            for i in range(3):
                if not (np.isfinite(cam[g, k, i]) and np.isfinite(world[g, k, i])):
                    return False, empty, False
    u = np.empty(20)
    v = np.empty(20)
    valid = np.zeros(20, np.bool_)
    px = np.empty(20)
    py = np.empty(20)
    pz = np.empty(20)
    in_view = np.zeros(G, np.bool_)
    corner_u = np.empty(8 * G)
    corner_v = np.empty(8 * G)
    n_corner = 0
    mesh_near = False
    for g in range(G):
        for k in range(8):
            px[k], py[k], pz[k] = cam[g, k, 0], cam[g, k, 1], cam[g, k, 2]
            valid[k] = pz[k] >= near_clip
        for e in range(12):
            a, b = edges[e, 0], edges[e, 1]
            za, zb = cam[g, a, 2], cam[g, b, 2]
            crosses = (za - near_clip) * (zb - near_clip) < 0
            t = (near_clip - za) / (zb - za) if crosses else 0.0
            px[8 + e] = cam[g, a, 0] + t * (cam[g, b, 0] - cam[g, a, 0])
            py[8 + e] = cam[g, a, 1] + t * (cam[g, b, 1] - cam[g, a, 1])
            pz[8 + e] = za + t * (zb - za)
            valid[8 + e] = crosses
        any_valid = False
        u_lo, u_hi, v_lo, v_hi, z_far, scale = inf, -inf, inf, -inf, 0.0, 0.0
        for q in range(20):
            if valid[q]:
                zz = near_clip if pz[q] < near_clip else pz[q]  # np.maximum
                any_valid = True
            else:
                zz = 1.0
            u[q] = fx * px[q] / zz + cx
            v[q] = fy * py[q] / zz + cy
            if valid[q]:
                u_lo, u_hi = min(u_lo, u[q]), max(u_hi, u[q])
                v_lo, v_hi = min(v_lo, v[q]), max(v_hi, v[q])
                z_far = max(z_far, zz)
                scale = max(scale, abs(u[q]) + abs(v[q]))
        on_image = any_valid and u_hi >= 0 and u_lo <= width and v_hi >= 0 and v_lo <= height
        is_box = kind[g] & 1 != 0
        if is_box:  # smallest extent of the valid points' projections on 16 directions
            w = inf
            for d in range(n_dir):
                c, s = width_dirs[0, d], width_dirs[1, d]
                hi, lo = -inf, inf
                for q in range(20):
                    if valid[q]:
                        pr = u[q] * c + v[q] * s
                        hi, lo = max(hi, pr), min(lo, pr)
                w = min(w, hi - lo)
            if on_image and _compare_lt(w, guard, 1e-12 * (1.0 + scale)) == _UNSURE:
                return False, empty, False
        else:
            w = 2.0 * inradius[g] * min_f / (near_clip if z_far < near_clip else z_far)
        thin = on_image and w < guard
        near = False
        out_l = out_r = out_t = out_b = True
        for k in range(8):
            x, y, z = cam[g, k, 0], cam[g, k, 1], cam[g, k, 2]
            near = near or z > 0
            out_l = out_l and fx * x + side_l * z < 0
            out_r = out_r and side_r * z - fx * x < 0
            out_t = out_t and fy * y + side_t * z < 0
            out_b = out_b and side_b * z - fy * y < 0
        near = near and not any_valid
        beyond = out_l or out_r or out_t or out_b
        in_view[g] = (on_image or near) and not beyond
        if near and not beyond and kind[g] & 4 != 0:
            mesh_near = True
        sel[g] = 0
        if thin or (on_image and kind[g] & 6 != 0):
            f = np.floor(u_lo) - 1.0
            u0 = 0 if 0.0 > f else int(f)
            f = np.ceil(u_hi) + 2.0
            u1 = int(width) if width < f else int(f)
            f = np.floor(v_lo) - 1.0
            v0 = 0 if 0.0 > f else int(f)
            f = np.ceil(v_hi) + 2.0
            v1 = int(height) if height < f else int(f)
            if u0 < u1 and v0 < v1:
                sel[g] = (1 if thin else 0) | (kind[g] & 6)
                rects[g, 0], rects[g, 1], rects[g, 2], rects[g, 3] = u0, u1, v0, v1
        if is_box:
            for k in range(8):
                if valid[k] and u[k] >= 0 and u[k] < width and v[k] >= 0 and v[k] < height:
                    corner_u[n_corner] = u[k]
                    corner_v[n_corner] = v[k]
                    n_corner += 1
    if not _hide_behind_boxes(world, p, kind, geoms, xmat, xpos, size, in_view):
        return False, empty, False
    for j in range(groups.shape[0]):
        groups[j] = 1
    for j in planes:
        groups[j] = 0
    for g in range(G):
        r = ray_index[g]
        if in_view[g] and r >= 0:
            groups[r] = 2 if kind[g] & 4 != 0 else 0
    corners = np.empty((2, n_corner))
    corners[0] = corner_u[:n_corner]
    corners[1] = corner_v[:n_corner]
    return True, corners, mesh_near


@compile_if_available
def _hide_behind_boxes(world, p, kind, geoms, xmat, xpos, size, in_view):
    """``RayModel._hidden_behind_boxes``: clears ``in_view`` of the geoms hidden behind a face
    of a box in view. False where an error bound leaves a decision open (``in_view`` is then
    partly updated; the caller discards it)."""
    G = world.shape[0]
    n_in, n_box = 0, 0
    for g in range(G):
        if in_view[g]:
            n_in += 1
            if kind[g] & 1 != 0:
                n_box += 1
    if n_box == 0 or n_in < 2:
        return True
    tol = _SLACK * _EPS
    state = np.zeros(G, np.int8)  # hidden: _FALSE, _TRUE, or _UNSURE (so far)
    normal = np.empty(3)
    centre = np.empty(3)
    ray = np.empty(3)
    rel = np.empty(3)
    err_rel = np.empty(3)
    for bi in range(G):
        if not (in_view[bi] and kind[bi] & 1 != 0):
            continue
        box = geoms[bi]
        for a in range(3):
            toward, err = 0.0, 0.0
            for i in range(3):
                term = xmat[box, 3 * i + a] * (p[i] - xpos[box, i])
                toward += term
                err += abs(term)
            front = _compare_lt(size[box, a] + 1e-9, abs(toward), tol * err)
            if front == _FALSE:
                continue
            if front == _UNSURE:
                return False
            side = 1.0 if toward >= 0 else -1.0
            half = size[box, a]
            nc, err_nc, height, err_h = 0.0, 0.0, 0.0, 0.0
            for i in range(3):
                normal[i] = xmat[box, 3 * i + a] * side
                centre[i] = xpos[box, i] + normal[i] * half
                nc += normal[i] * centre[i]
                err_nc += abs(normal[i] * centre[i])
                height += normal[i] * (p[i] - centre[i])
                err_h += abs(normal[i] * (p[i] - centre[i]))
            err_nc *= tol
            err_h *= tol
            b1 = 1 if a == 0 else 0
            b2 = 1 if a == 2 else 2
            for g in range(G):
                if not in_view[g] or g == bi or state[g] == _TRUE:
                    continue
                status = _TRUE  # all 8 corners behind the face and crossing it inside
                for k in range(8):
                    npt, err_d = 0.0, 0.0
                    for i in range(3):
                        npt += normal[i] * world[g, k, i]
                        err_d += abs(normal[i] * world[g, k, i])
                    depth = npt - nc
                    err_d = tol * (err_d + abs(depth)) + err_nc
                    behind = _compare_lt(depth, -1e-9, err_d)
                    if behind == _FALSE:
                        status = _FALSE
                        break
                    if behind == _UNSURE:
                        status = _UNSURE
                    den = height - depth
                    if not den > err_h + err_d:
                        status = _UNSURE
                        continue
                    t = height / den
                    err_t = (abs(depth) * err_h + abs(height) * err_d) / (den * den) + tol * abs(t)
                    for i in range(3):
                        ray[i] = world[g, k, i] - p[i]
                        rel[i] = (p[i] + t * ray[i]) - centre[i]
                        err_rel[i] = err_t * abs(ray[i]) + tol * (
                            abs(p[i]) + abs(t * ray[i]) + abs(centre[i]))
                    for b in (b1, b2):
                        along, err_a, err_s = 0.0, 0.0, 0.0
                        for i in range(3):
                            along += rel[i] * xmat[box, 3 * i + b]
                            err_a += abs(xmat[box, 3 * i + b]) * err_rel[i]
                            err_s += abs(rel[i] * xmat[box, 3 * i + b])
                        inside = _compare_lt(abs(along), size[box, b] * (1 - 1e-9),
                                             err_a + tol * err_s)
                        if inside == _FALSE:
                            status = _FALSE
                            break
                        if inside == _UNSURE:
                            status = _UNSURE
                    if status == _FALSE:
                        break
                if status == _TRUE or status == _UNSURE:
                    state[g] = status
    for g in range(G):
        if state[g] == _UNSURE:
            return False
        if state[g] == _TRUE:
            in_view[g] = False
    return True


@compile_if_available
def fill_silhouette(mask, support, dirs, u0, u1, v0, v1):
    """``RayModel._silhouette_mask``'s fill of one mesh: within [u0, u1) x [v0, v1) of the
    (H, W) bool ``mask``, sets the pixels (u, v) with u >= every bound of the directions with
    d0 < 0 and u <= every bound of those with d0 > 0, bound = (support - d1 * v) / d0, as the
    numpy code computes them (a NaN bound, as its max/min, selects nothing)."""
    n = dirs.shape[1]
    for row in range(v0, v1):
        r = np.float64(row)
        lo, hi = -np.inf, np.inf
        for d in range(n):
            d0 = dirs[0, d]
            bound = (support[d] - dirs[1, d] * r) / d0
            if d0 < 0 and lo == lo and (bound > lo or bound != bound):  # np.max: NaN wins
                lo = bound
            elif d0 > 0 and hi == hi and (bound < hi or bound != bound):
                hi = bound
        for col in range(u0, u1):
            c = np.float64(col)
            if c >= lo and c <= hi:
                mask[row, col] = True
