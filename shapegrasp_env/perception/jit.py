"""Optional compiled kernels (numba) for perception: the per-pixel normal stage, segment
labelling, pixel lists and overlaps, RANSAC inlier counts, the planar rim dilation and the
accessibility sweep's hit counts.

Each kernel computes exactly what the numpy code it replaces computes, operation for
operation in the same order and precision (float32 where the numpy code is float32; numba
does not reassociate or fuse floating-point operations unless asked), so the detections are
identical with and without numba; ``tests/test_perception_jit.py`` checks that. Kernels are
compiled on first use and cached on disk (``cache=True``: the next process loads them in
well under a second). Without numba (``pip install numba``, or the ``fast`` extra) or with
``SHAPEGRASP_JIT=0`` in the environment the numpy code runs.
"""

from __future__ import annotations

import os

import numpy as np

try:  # optional dependency
    import numba
except ImportError:  # pragma: no cover - depends on the installation
    numba = None

AVAILABLE = numba is not None
# read by the callers at every call, so tests can switch between the two paths
ENABLED = AVAILABLE and os.environ.get("SHAPEGRASP_JIT", "1") != "0"


def compile_if_available(fn):
    """``numba.njit(cache=True)`` when numba is installed, else the plain function (never
    called then: the callers take the numpy path).

    ``error_model="numpy"``: a float division by zero gives inf/NaN, as in numpy, instead of
    raising ZeroDivisionError. The per-division check of the default model is a branch that
    keeps LLVM from vectorizing a loop (the sensor's noise kernel ran 6x slower with it);
    the kernels never divide by zero on the paths they take, so the results are the same.
    """
    if not AVAILABLE:
        return fn
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)


@compile_if_available
def surface_normals(flat, points, valid, h, w, k, min_valid_fraction, has, curvature, normal):
    """The per-pixel stage of ``normals.estimate_surface`` on the flat (10, H * W) channels:
    fills ``has`` (H * W,), ``curvature`` (H * W,) and ``normal`` (H * W, 3) on the rows
    ``k .. H - k`` (the caller initialises the others)."""
    n_px = h * w
    one = np.float32(1.0)
    zero = np.float32(0.0)
    two = np.float32(2.0)
    tiny = np.float32(1e-12)
    inv_full = np.empty(n_px, np.float32)
    m = np.empty((3, n_px), np.float32)
    for p in range(n_px):
        s = flat[0, p]
        inv_full[p] = one / (s if s > 0 else one)
        for i in range(3):
            m[i, p] = flat[1 + i, p] * inv_full[p]
    # row by row through views: the kernel indexes each view by the column alone (no
    # flat-index arithmetic per access), ~25 % faster than one loop over flat pixels
    for row in range(k, h - k):
        p0 = row * w
        here = m[:, p0:p0 + w]
        right, left = m[:, p0 + k:p0 + k + w], m[:, p0 - k:p0 - k + w]
        below, above = m[:, p0 + k * w:p0 + k * w + w], m[:, p0 - k * w:p0 - k * w + w]
        ch, inv_row, pts = flat[:, p0:p0 + w], inv_full[p0:p0 + w], points[p0:p0 + w]
        val, has_row = valid[p0:p0 + w], has[p0:p0 + w]
        curv_row, nrm_row = curvature[p0:p0 + w], normal[p0:p0 + w]
        for col in range(w):
            tu0 = right[0, col] - left[0, col]
            tu1 = right[1, col] - left[1, col]
            tu2 = right[2, col] - left[2, col]
            tv0 = below[0, col] - above[0, col]
            tv1 = below[1, col] - above[1, col]
            tv2 = below[2, col] - above[2, col]
            nx = tu1 * tv2 - tu2 * tv1
            ny = tu2 * tv0 - tu0 * tv2
            nz = tu0 * tv1 - tu1 * tv0
            nrm = np.sqrt(nx * nx + ny * ny + nz * nz)
            facing = nx * pts[col, 0] + ny * pts[col, 1] + nz * pts[col, 2]
            sign = -one if facing > 0 else one
            scale = sign / (nrm if nrm > 0 else one)
            nx, ny, nz = nx * scale, ny * scale, nz * scale
            inv = inv_row[col]
            m0, m1, m2 = here[0, col], here[1, col], here[2, col]
            v00 = ch[4, col] * inv - m0 * m0
            v01 = ch[5, col] * inv - m0 * m1
            v02 = ch[6, col] * inv - m0 * m2
            v11 = ch[7, col] * inv - m1 * m1
            v12 = ch[8, col] * inv - m1 * m2
            v22 = ch[9, col] * inv - m2 * m2
            trace = v00 + v11 + v22
            along = (nx * nx * v00 + ny * ny * v11 + nz * nz * v22
                     + two * (nx * ny * v01 + nx * nz * v02 + ny * nz * v12))
            ok = (val[col] and ch[0, col] >= min_valid_fraction and trace > tiny and nrm > 0
                  and k <= col < w - k)
            has_row[col] = ok
            # np.maximum(along, 0.0) keeps a -0.0 (it returns its first argument unless less)
            curv_row[col] = ((along if along >= zero else zero) / trace if ok
                             else np.float32(np.inf))
            f = one if ok else zero
            nrm_row[col, 0] = nx * f
            nrm_row[col, 1] = ny * f
            nrm_row[col, 2] = nz * f


@compile_if_available
def segment_labels(node, z, nx, ny, nz, t_depth, cos_t, depth_floor, h, w):
    """``segmentation._component_labels`` of one threshold set after its node mask (flat
    (H * W,) uint8 ``node``; ``z`` and the normal components flat float32; thresholds as
    float32, as numpy compares them): the pair predicate and the 4-connected components of
    the pixel-pair graph, numbered 1, 2, ... in raster order of their first pixel (as
    ``scipy.ndimage.label`` numbers them on the (2H, 2W) grid); 0 for pixels in none. Also
    returns the pixels per label (``np.bincount`` of the labels), counted in the last pass."""
    n = h * w
    # the pair predicate; right[p] pairs p with p + 1, down[p] p with p + w (uint8: numba's
    # bool arrays do not vectorize)
    right = np.zeros(n, np.uint8)
    down = np.zeros(n, np.uint8)
    for p in range(n - 1):
        zf = max(z[p], depth_floor)  # np.maximum(z, floor)
        t_z = t_depth * (zf * zf)
        cos = nx[p] * nx[p + 1] + ny[p] * ny[p + 1] + nz[p] * nz[p + 1]
        right[p] = (node[p] & node[p + 1] & np.uint8(abs(z[p] - z[p + 1]) < t_z)
                    & np.uint8(cos > cos_t))
    for p in range(n - w):
        zf = max(z[p], depth_floor)
        t_z = t_depth * (zf * zf)
        cos = nx[p] * nx[p + w] + ny[p] * ny[p + w] + nz[p] * nz[p + w]
        down[p] = (node[p] & node[p + w] & np.uint8(abs(z[p] - z[p + w]) < t_z)
                   & np.uint8(cos > cos_t))
    # two-pass labelling: provisional labels in raster order, union-find on them (the
    # smaller label stays the root, so a component's root is the label of its first pixel)
    labels = np.zeros(n, np.intp)
    parent = np.zeros(n // 2 + 2, np.intp)
    count = 0
    # rows and columns as loop counters: a modulo per pixel (p % w) cost ~20 % of the kernel
    for row in range(h):
        for col in range(w):
            p = row * w + col
            if not node[p]:
                continue
            left = labels[p - 1] if col != 0 and right[p - 1] else 0  # right[row end] = 0
            up = labels[p - w] if row != 0 and down[p - w] else 0
            if left == 0 and up == 0:
                count += 1
                if count >= len(parent):
                    grown = np.zeros(2 * len(parent), np.intp)
                    grown[:len(parent)] = parent
                    parent = grown
                parent[count] = count
                labels[p] = count
            elif up == 0:
                labels[p] = left
            else:
                labels[p] = up
                if left != 0 and left != up:
                    _union(parent, left, up)
    final = np.zeros(count + 1, np.intp)
    k = 0
    for lab in range(1, count + 1):
        root = _find(parent, lab)
        if root == lab:
            k += 1
            final[lab] = k
        else:
            final[lab] = final[root]
    counts = np.zeros(k + 1, np.intp)
    for p in range(n):
        lab = final[labels[p]]
        labels[p] = lab
        counts[lab] += 1
    return labels, counts


@compile_if_available
def _find(parent, p):
    while parent[p] != p:
        parent[p] = parent[parent[p]]
        p = parent[p]
    return p


@compile_if_available
def _union(parent, a, b):
    """Joins the sets of ``a`` and ``b``; the smaller root stays the root."""
    ra, rb = _find(parent, a), _find(parent, b)
    if ra < rb:
        parent[rb] = ra
    elif rb < ra:
        parent[ra] = rb


@compile_if_available
def sphere_inlier_counts(px, py, pz, nx, ny, nz, seg, c, r, tau, cos_t, eps):
    """Inliers of each of H sphere hypotheses (``c`` (H, 3), ``r`` (H,)) among the points
    of its segment ``seg[h]`` (components (S, M)): ``fitting._sphere_residuals`` and
    ``_inliers``, counted without the (H, M) arrays."""
    H = len(seg)
    M = px.shape[1]
    out = np.zeros(H, np.intp)
    for h in range(H):
        s = seg[h]
        cx, cy, cz, rh = c[h, 0], c[h, 1], c[h, 2], r[h]
        n_in = 0
        for m in range(M):
            vx, vy, vz = px[s, m] - cx, py[s, m] - cy, pz[s, m] - cz
            d = np.sqrt(vx * vx + vy * vy + vz * vz)
            res = abs(d - rh)
            cos_n = (vx * nx[s, m] + vy * ny[s, m] + vz * nz[s, m]) / (d if d >= eps else eps)
            if res < tau and cos_n > cos_t:
                n_in += 1
        out[h] = n_in
    return out


@compile_if_available
def cylinder_inlier_counts(px, py, pz, nx, ny, nz, seg, c, u, r, tau, cos_t, eps):
    """As ``sphere_inlier_counts`` for infinite cylinders (axis ``u`` (H, 3) through ``c``):
    ``fitting._cylinder_residuals``."""
    H = len(seg)
    M = px.shape[1]
    out = np.zeros(H, np.intp)
    for h in range(H):
        s = seg[h]
        cx, cy, cz, rh = c[h, 0], c[h, 1], c[h, 2], r[h]
        ux, uy, uz = u[h, 0], u[h, 1], u[h, 2]
        n_in = 0
        for m in range(M):
            vx, vy, vz = px[s, m] - cx, py[s, m] - cy, pz[s, m] - cz
            along = vx * ux + vy * uy + vz * uz
            rx, ry, rz = vx - along * ux, vy - along * uy, vz - along * uz
            d = np.sqrt(rx * rx + ry * ry + rz * rz)
            res = abs(d - rh)
            cos_n = (rx * nx[s, m] + ry * ny[s, m] + rz * nz[s, m]) / (d if d >= eps else eps)
            if res < tau and cos_n > cos_t:
                n_in += 1
        out[h] = n_in
    return out


@compile_if_available
def plane_inlier_counts(px, py, pz, nx, ny, nz, p0, n0, tau, cos_t):
    """Inliers of (S, K) plane hypotheses (point ``p0``, normal ``n0``: (S, K, 3)) among the
    (S, M) points of their segment, as ``fitting.fit_planes`` scores them."""
    S, K = p0.shape[0], p0.shape[1]
    M = px.shape[1]
    out = np.zeros((S, K), np.intp)
    for s in range(S):
        for k in range(K):
            qx, qy, qz = p0[s, k, 0], p0[s, k, 1], p0[s, k, 2]
            ax, ay, az = n0[s, k, 0], n0[s, k, 1], n0[s, k, 2]
            n_in = 0
            for m in range(M):
                res = abs((px[s, m] - qx) * ax + (py[s, m] - qy) * ay + (pz[s, m] - qz) * az)
                cos_n = abs(nx[s, m] * ax + ny[s, m] * ay + nz[s, m] * az)
                if res < tau and cos_n > cos_t:
                    n_in += 1
            out[s, k] = n_in
    return out


@compile_if_available
def dilate_square(mask, half):
    """``scipy.ndimage.maximum_filter(mask, size=2 * half + 1)`` of a 2-D uint8 0/1 mask
    (its 'reflect' border adds nothing to a maximum: the window's part inside the image)."""
    h, w = mask.shape
    rows = np.zeros((h, w), np.uint8)
    for r in range(h):
        for c in range(w):
            if mask[r, c]:
                lo, hi = max(c - half, 0), min(c + half + 1, w)
                for x in range(lo, hi):
                    rows[r, x] = 1
    out = np.zeros((h, w), np.uint8)
    for r in range(h):
        lo, hi = max(r - half, 0), min(r + half + 1, h)
        for y in range(lo, hi):
            for c in range(w):
                out[r, c] |= rows[y, c]
    return out.view(np.bool_)


@compile_if_available
def pixels_of_labels(labels, counts, keep):
    """The sorted pixel indices of each label in ``keep``, concatenated in ``keep``'s order,
    and where each label's run starts (``len(keep) + 1`` offsets): one scan of the image."""
    starts = np.zeros(len(keep) + 1, np.intp)
    slot = np.full(len(counts), -1, np.intp)
    for i in range(len(keep)):
        starts[i + 1] = starts[i] + counts[keep[i]]
        slot[keep[i]] = i
    fill = starts[:-1].copy()
    out = np.empty(starts[-1], np.intp)
    for p in range(len(labels)):
        i = slot[labels[p]]
        if i >= 0:
            out[fill[i]] = p
            fill[i] += 1
    return out, starts


@compile_if_available
def best_iou(pixels, labels, counts):
    """``segmentation._best_iou``: the largest intersection-over-union of a pixel set with
    the regions of a label image (the first of equal overlaps, as ``np.argmax``)."""
    inter = np.zeros(len(counts), np.intp)
    n_other = 0
    for p in pixels:
        lab = labels[p]
        if lab > 0:
            inter[lab] += 1
            n_other += 1
    if n_other == 0:
        return 0.0
    best = 0
    for lab in range(1, len(counts)):
        if inter[lab] > inter[best]:
            best = lab
    i = inter[best]
    return i / (len(pixels) + counts[best] - i)


@compile_if_available
def inside_volume(local, half_x, half_y, z_behind, reach):
    """The refinement objective's volume test on (G, 3, n) hand-frame coordinates: the (G, n)
    0/1 float64 mask of ``|x| < half_x, |y| < half_y, -z_behind < z < reach`` and the count
    per pose (``environment._VolumeObjective.__call__``)."""
    G, _, n = local.shape
    inside = np.zeros((G, n))
    count = np.zeros(G, np.intp)
    for g in range(G):
        c = 0
        for i in range(n):
            if (abs(local[g, 0, i]) < half_x and abs(local[g, 1, i]) < half_y
                    and local[g, 2, i] > -z_behind and local[g, 2, i] < reach):
                inside[g, i] = 1.0
                c += 1
        count[g] = c
    return inside, count


@compile_if_available
def box_hit_counts(product, offset, half_x, half_y, z_back, z_front):
    """``environment.sweep_collisions``' test of one chunk of p poses: ``product`` (3p, n)
    holds the points' coordinates along the poses' x axes, then y, then z axes, ``offset``
    (3p,) the origins' coordinates; per pose the points with ``|x| < half_x``,
    ``|y| < half_y`` and ``z_back < z < z_front`` (``local = product - offset``), counted
    without the (3p, n) difference and mask arrays."""
    p = len(offset) // 3
    n = product.shape[1]
    out = np.zeros(p, np.intp)
    for j in range(p):
        ox, oy, oz = offset[j], offset[p + j], offset[2 * p + j]
        px, py, pz = product[j], product[p + j], product[2 * p + j]
        c = 0
        for i in range(n):
            x = px[i] - ox
            y = py[i] - oy
            z = pz[i] - oz
            c += (abs(x) < half_x) & (abs(y) < half_y) & (z > z_back) & (z < z_front)
        out[j] = c
    return out
