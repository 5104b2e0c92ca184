"""Batched RANSAC of spheres, cylinders and planes on all segments of a frame at once.

Every segment contributes the same number ``M`` of points (a uniform sample with
replacement, so the inlier ratio of the sample estimates the segment's), which lets all
hypotheses of all segments be scored in one (S, K, M) array operation. Hypotheses use point
normals: a sphere from two oriented points (the nearest point of their normal lines), a
cylinder from two (axis = n1 x n2), a plane from one. The best hypothesis per segment is then
refined by least squares on its inliers (algebraic sphere; normal-scatter axis + circle;
PCA plane). The inlier test is deliberately loose (paper): distance and normal agreement.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shapegrasp_env.perception import jit
from shapegrasp_env.perception.vec import cross

_EPS = 1e-12
_GN_STEPS = 3


@dataclass(frozen=True)
class BatchFit:
    """One model family fitted to S segments (camera frame)."""

    params: dict[str, np.ndarray]  # per-segment arrays, model-specific
    inliers: np.ndarray  # (S, M) bool, final inlier mask of the sample
    inlier_ratio: np.ndarray  # (S,)
    cost: np.ndarray  # (S,) truncated squared residual (MSAC) over all sample points
    ok: np.ndarray  # (S,) a valid model came out


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product over the last axis, broadcasting (faster than einsum on big stacks)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _normalize(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.sqrt(_dot(v, v))
    return v / np.maximum(n, _EPS)[..., None], n


def _gram(A: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(S, k, k) weighted normal matrices sum_m w A_m A_m^T of (S, M, k) rows."""
    return np.matmul((A * w[..., None]).transpose(0, 2, 1), A)


def _rhs(A: np.ndarray, y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(S, k) weighted right-hand sides sum_m w y_m A_m."""
    return np.matmul((y * w)[:, None, :], A)[:, 0]


def _inliers(res: np.ndarray, cos_n: np.ndarray, tau: float, cos_t: float) -> np.ndarray:
    """Points within ``tau`` of the model whose normals agree with it (what hypothesis
    selection needs)."""
    return (res < tau) & (cos_n > cos_t)


def _score(res: np.ndarray, cos_n: np.ndarray, tau: float, cos_t: float):
    """Inlier mask and truncated squared residual (normals disagreeing count as tau)."""
    good = _inliers(res, cos_n, tau, cos_t)
    eff = np.where(good, res, tau)
    return good, eff * eff


def _pick(valid: np.ndarray, inl: np.ndarray) -> np.ndarray:
    """Index of the hypothesis with most inliers per segment (invalid ones count -1)."""
    counts = np.where(valid, inl.sum(axis=-1), -1)
    return np.argmax(counts, axis=1)


def _pick_valid(valid: np.ndarray, inl_valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``_pick`` when only the valid hypotheses were scored: ``inl_valid`` (V, M) holds the
    inlier masks of ``valid``'s True entries in row-major order. Returns the index per
    segment and its (S, M) inlier mask (all False where a segment has no valid one)."""
    S, K = valid.shape
    counts = np.full((S, K), -1, dtype=np.intp)
    counts[valid] = inl_valid.sum(axis=1)
    best = np.argmax(counts, axis=1)
    row = np.full((S, K), -1, dtype=np.intp)
    row[valid] = np.arange(len(inl_valid))
    row = row[np.arange(S), best]
    mask = np.zeros((S, inl_valid.shape[1]), dtype=bool)
    mask[row >= 0] = inl_valid[row[row >= 0]]
    return best, mask


def _best_valid(residuals, P, N, valid: np.ndarray, tau: float, cos_t: float,
                *params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``_pick_valid`` of (S, K) hypotheses with ``residuals(P, N, *params)`` (``P``, ``N``:
    (S, M) components; ``params``: (S, K, ...) per hypothesis), scoring only the valid
    ones, each against the points of its segment."""
    seg = np.nonzero(valid)[0]
    if jit.ENABLED:  # count the inliers compiled; then the winners' masks as below
        return _best_valid_jit(residuals, P, N, valid, seg, tau, cos_t, *params)
    res, cos_n = residuals(tuple(p[seg] for p in P), tuple(n[seg] for n in N),
                           *(q[valid] for q in params))
    return _pick_valid(valid, _inliers(res, cos_n, tau, cos_t))


def _best_valid_jit(residuals, P, N, valid: np.ndarray, seg: np.ndarray, tau: float,
                    cos_t: float, *params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``_best_valid`` with the inliers of the valid hypotheses counted by a compiled kernel
    (the same residuals); only each segment's winner gets its mask computed here."""
    S, K = valid.shape
    kernel = (jit.sphere_inlier_counts if residuals is _sphere_residuals
              else jit.cylinder_inlier_counts)
    counts = np.full((S, K), -1, dtype=np.intp)
    counts[valid] = kernel(*P, *N, seg, *(np.ascontiguousarray(q[valid]) for q in params),
                           tau, cos_t, _EPS)
    best = np.argmax(counts, axis=1)
    won = np.flatnonzero(valid[np.arange(S), best])
    mask = np.zeros((S, P[0].shape[1]), dtype=bool)
    if len(won):
        res, cos_n = residuals(tuple(p[won] for p in P), tuple(n[won] for n in N),
                               *(q[won, best[won]] for q in params))
        mask[won] = _inliers(res, cos_n, tau, cos_t)
    return best, mask


def _sample_pairs(P: np.ndarray, N: np.ndarray, rng: np.random.Generator, iterations: int):
    """``iterations`` random pairs of oriented points per segment: p1, p2, n1, n2 (S, K, 3)."""
    S, M, _ = P.shape
    rows = np.arange(S)[:, None]
    ij = rng.integers(0, M, size=(S, iterations, 2))
    return P[rows, ij[..., 0]], P[rows, ij[..., 1]], N[rows, ij[..., 0]], N[rows, ij[..., 1]]


def _take(a: np.ndarray, idx: np.ndarray) -> np.ndarray:
    return a[np.arange(a.shape[0]), idx]


def _components(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x, y, z of (S, M, 3) as contiguous (S, M) arrays: the residuals below then run on
    contiguous memory instead of 3-strided views (about twice as fast)."""
    return tuple(np.ascontiguousarray(a[..., i]) for i in range(3))


def _sphere_residuals(P, N, c, r):
    """|distance - r| and the cosine between point normal and radial direction of (H, M)
    points (``P``, ``N``: their components) against H spheres (``c``: (H, 3)): (H, M)."""
    vx, vy, vz = (p - c[:, None, i] for i, p in enumerate(P))
    d = np.sqrt(vx * vx + vy * vy + vz * vz)
    res = np.abs(d - r[:, None])
    cos_n = (vx * N[0] + vy * N[1] + vz * N[2]) / np.maximum(d, _EPS)
    return res, cos_n


def fit_spheres(P: np.ndarray, N: np.ndarray, rng: np.random.Generator, iterations: int,
                tau: float, cos_t: float, r_min: float, r_max: float) -> BatchFit:
    """RANSAC spheres on (S, M, 3) points with normals; radius hypotheses in [r_min, r_max]."""
    S, M, _ = P.shape
    p1, p2, n1, n2 = _sample_pairs(P, N, rng, iterations)
    b = _dot(n1, n2)
    w0 = p1 - p2
    d, e = _dot(n1, w0), _dot(n2, w0)
    den = 1.0 - b * b
    den_s = np.where(den > 1e-4, den, 1.0)
    s = (b * e - d) / den_s
    t = (e - b * d) / den_s
    q1 = p1 + s[..., None] * n1
    q2 = p2 + t[..., None] * n2
    c = (q1 + q2) / 2
    r = -(s + t) / 2
    gap = np.sqrt(_dot(q1 - q2, q1 - q2))
    valid = (den > 1e-4) & (s < 0) & (t < 0) & (gap < 0.5 * r)
    valid &= (r > 0.5 * r_min) & (r < 1.5 * r_max)
    Pc, Nc = _components(P), _components(N)
    best, mask = _best_valid(_sphere_residuals, Pc, Nc, valid, tau, cos_t, c, r)
    # algebraic refinement on the inliers: |p|^2 = 2 c.p + (r^2 - |c|^2)
    A = np.concatenate([2 * P, np.ones((S, M, 1))], axis=2)
    y = _dot(P, P)
    w = mask.astype(float)
    AtA = _gram(A, w) + 1e-12 * np.eye(4)
    Aty = _rhs(A, y, w)
    enough = mask.sum(axis=1) >= 8
    sol = np.linalg.solve(np.where(enough[:, None, None], AtA, np.eye(4)), Aty[..., None])[..., 0]
    c_ref = sol[:, :3]
    r_ref = np.sqrt(np.maximum(sol[:, 3] + _dot(c_ref, c_ref), 0.0))
    c_fin = np.where(enough[:, None], c_ref, _take(c, best))
    r_fin = np.where(enough, r_ref, _take(r, best))
    # geometric refinement (Gauss-Newton on |p - c| - r): the algebraic fit of a partial,
    # noisy cap is biased towards small radii
    for _ in range(_GN_STEPS):
        v = P - c_fin[:, None]
        dist = np.maximum(np.sqrt(_dot(v, v)), _EPS)
        f = dist - r_fin[:, None]
        J = np.concatenate([-v / dist[..., None], -np.ones((S, M, 1))], axis=2)
        JtJ = _gram(J, w) + 1e-9 * np.eye(4)
        Jtf = _rhs(J, f, w)
        step = np.linalg.solve(JtJ, -Jtf[..., None])[..., 0]
        step = np.where(enough[:, None], step, 0.0)
        c_fin = c_fin + step[:, :3]
        r_fin = r_fin + step[:, 3]
    res, cos_n = _sphere_residuals(Pc, Nc, c_fin, r_fin)
    inl, cost = _score(res, cos_n, tau, cos_t)
    ok = _take(valid, best) & (r_fin > 0)
    return BatchFit(params={"center": c_fin, "radius": r_fin}, inliers=inl,
                    inlier_ratio=inl.mean(axis=1), cost=cost.mean(axis=1), ok=ok)


def _cylinder_residuals(P, N, c, u, r):
    """As ``_sphere_residuals`` for H infinite cylinders (axis ``u`` through ``c``)."""
    vx, vy, vz = (p - c[:, None, i] for i, p in enumerate(P))
    ux, uy, uz = (u[:, None, i] for i in range(3))
    along = vx * ux + vy * uy + vz * uz
    rx, ry, rz = vx - along * ux, vy - along * uy, vz - along * uz
    d = np.sqrt(rx * rx + ry * ry + rz * rz)
    res = np.abs(d - r[:, None])
    cos_n = (rx * N[0] + ry * N[1] + rz * N[2]) / np.maximum(d, _EPS)
    return res, cos_n


def fit_cylinders(P: np.ndarray, N: np.ndarray, rng: np.random.Generator, iterations: int,
                  tau: float, cos_t: float, r_min: float, r_max: float) -> BatchFit:
    """RANSAC infinite cylinders (axis through ``center``); radius hypotheses bounded."""
    p1, p2, n1, n2 = _sample_pairs(P, N, rng, iterations)
    u, sin_a = _normalize(cross(n1, n2))
    # the normal lines, projected onto the plane orthogonal to the axis, meet on the axis
    m1, _ = _normalize(n1 - _dot(n1, u)[..., None] * u)
    m2, _ = _normalize(n2 - _dot(n2, u)[..., None] * u)
    w0 = p1 - p2
    w0 = w0 - _dot(w0, u)[..., None] * u
    b = _dot(m1, m2)
    d, e = _dot(m1, w0), _dot(m2, w0)
    den = 1.0 - b * b
    den_s = np.where(den > 1e-4, den, 1.0)
    s = (b * e - d) / den_s
    t = (e - b * d) / den_s
    c = p1 + s[..., None] * m1
    r = -(s + t) / 2
    valid = (sin_a > np.sin(np.radians(8.0))) & (s < 0) & (t < 0)
    valid &= (r > 0.5 * r_min) & (r < 1.5 * r_max)
    Pc, Nc = _components(P), _components(N)
    best, mask = _best_valid(_cylinder_residuals, Pc, Nc, valid, tau, cos_t, c, u, r)
    u_b, c_b, r_b = _take(u, best), _take(c, best), _take(r, best)
    w = mask.astype(float)
    enough = mask.sum(axis=1) >= 8
    # axis: the direction the inlier normals are most orthogonal to
    scatter = _gram(N, w)
    _, vecs = np.linalg.eigh(scatter + 1e-12 * np.eye(3))
    u_ref = vecs[:, :, 0]
    u_ref *= np.where(_dot(u_ref, u_b) < 0, -1.0, 1.0)[:, None]
    u_fin = np.where(enough[:, None], u_ref, u_b)
    # circle fit (Kasa) in the plane orthogonal to the axis
    helper = np.where(np.abs(u_fin[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    e1, _ = _normalize(cross(u_fin, helper))
    e2 = cross(u_fin, e1)
    v = P - c_b[:, None]
    x, y = _dot(v, e1[:, None]), _dot(v, e2[:, None])
    A = np.stack([2 * x, 2 * y, np.ones_like(x)], axis=2)
    rhs = x * x + y * y
    AtA = _gram(A, w) + 1e-12 * np.eye(3)
    Atb = _rhs(A, rhs, w)
    sol = np.linalg.solve(np.where(enough[:, None, None], AtA, np.eye(3)), Atb[..., None])[..., 0]
    a, bb = sol[:, 0], sol[:, 1]
    r_ref = np.sqrt(np.maximum(sol[:, 2] + a * a + bb * bb, 0.0))
    for _ in range(_GN_STEPS):  # geometric circle fit, see fit_spheres
        dx, dy = x - a[:, None], y - bb[:, None]
        dist = np.maximum(np.sqrt(dx * dx + dy * dy), _EPS)
        f = dist - r_ref[:, None]
        J = np.stack([-dx / dist, -dy / dist, -np.ones_like(dist)], axis=2)
        JtJ = _gram(J, w) + 1e-9 * np.eye(3)
        Jtf = _rhs(J, f, w)
        step = np.linalg.solve(JtJ, -Jtf[..., None])[..., 0]
        step = np.where(enough[:, None], step, 0.0)
        a, bb, r_ref = a + step[:, 0], bb + step[:, 1], r_ref + step[:, 2]
    c_ref = c_b + a[:, None] * e1 + bb[:, None] * e2
    c_fin = np.where(enough[:, None], c_ref, c_b)
    r_fin = np.where(enough, r_ref, r_b)
    res, cos_n = _cylinder_residuals(Pc, Nc, c_fin, u_fin, r_fin)
    inl, cost = _score(res, cos_n, tau, cos_t)
    # bound the infinite cylinder by its extreme inliers along the axis
    h = _dot(P - c_fin[:, None], u_fin[:, None])
    has = inl.any(axis=1)
    h_lo = np.where(has, np.where(inl, h, np.inf).min(axis=1), 0.0)
    h_hi = np.where(has, np.where(inl, h, -np.inf).max(axis=1), 0.0)
    mid = np.where(has, (h_lo + h_hi) / 2, 0.0)
    height = np.where(has, h_hi - h_lo, 0.0)
    c_fin = c_fin + mid[:, None] * u_fin
    ok = _take(valid, best) & (r_fin > 0) & has
    return BatchFit(params={"center": c_fin, "axis": u_fin, "radius": r_fin, "height": height},
                    inliers=inl, inlier_ratio=inl.mean(axis=1), cost=cost.mean(axis=1), ok=ok)


def fit_planes(P: np.ndarray, N: np.ndarray, rng: np.random.Generator, iterations: int,
               tau: float, cos_t: float) -> BatchFit:
    """RANSAC planes from single oriented points, refined by PCA of the inliers."""
    S, M, _ = P.shape
    rows = np.arange(S)[:, None]
    i = rng.integers(0, M, size=(S, iterations))
    p0, n0 = P[rows, i], N[rows, i]
    (px, py, pz), (nx, ny, nz) = _components(P), _components(N)
    valid = _dot(n0, n0) > 0.5
    if jit.ENABLED:  # the same counts compiled, then the winners' masks alone
        counts = jit.plane_inlier_counts(px, py, pz, nx, ny, nz, p0, n0, tau, cos_t)
        best = np.argmax(np.where(valid, counts, -1), axis=1)
        q, a = _take(p0, best), _take(n0, best)
        res = np.abs((px - q[:, None, 0]) * a[:, None, 0] + (py - q[:, None, 1]) * a[:, None, 1]
                     + (pz - q[:, None, 2]) * a[:, None, 2])
        cos_n = np.abs(nx * a[:, None, 0] + ny * a[:, None, 1] + nz * a[:, None, 2])
        mask = _inliers(res, cos_n, tau, cos_t)
    else:
        ax, ay, az = (n0[:, :, None, j] for j in range(3))
        res = np.abs((px[:, None] - p0[:, :, None, 0]) * ax
                     + (py[:, None] - p0[:, :, None, 1]) * ay
                     + (pz[:, None] - p0[:, :, None, 2]) * az)
        cos_n = np.abs(nx[:, None] * ax + ny[:, None] * ay + nz[:, None] * az)
        inl = _inliers(res, cos_n, tau, cos_t)
        best = _pick(valid, inl)
        mask = _take(inl, best)
    w = mask.astype(float)
    cnt = np.maximum(w.sum(axis=1), 1.0)
    mean = np.matmul(w[:, None, :], P)[:, 0] / cnt[:, None]
    d = P - mean[:, None]
    cov = _gram(d, w) / cnt[:, None, None]
    _, vecs = np.linalg.eigh(cov + 1e-15 * np.eye(3))
    n_ref = vecs[:, :, 0]
    enough = mask.sum(axis=1) >= 8
    n_fin = np.where(enough[:, None], n_ref, _take(n0, best))
    p_fin = np.where(enough[:, None], mean, _take(p0, best))
    n_fin *= np.where(_dot(n_fin, p_fin) > 0, -1.0, 1.0)[:, None]  # face the camera
    res = np.abs(_dot(P - p_fin[:, None], n_fin[:, None]))
    cos_n = np.abs(_dot(N, n_fin[:, None]))
    inl, cost = _score(res, cos_n, tau, cos_t)
    ok = _take(valid, best)
    return BatchFit(params={"point": p_fin, "normal": n_fin}, inliers=inl,
                    inlier_ratio=inl.mean(axis=1), cost=cost.mean(axis=1), ok=ok)


def inlier_ratios(family: str, P: np.ndarray, N: np.ndarray, params: dict[str, np.ndarray],
                  tau: float, cos_t: float) -> np.ndarray:
    """(S,) inlier share of the given (S,) models of ``family`` ("plane": point, normal;
    "sphere": center, radius; "cylinder": center, axis, radius) on (S, M, 3) points with
    normals, by the inlier test of the fits above (how well last frame's primitive still
    explains a segment: ``perception.warm``)."""
    if family == "plane":
        res = np.abs(_dot(P - params["point"][:, None], params["normal"][:, None]))
        cos_n = np.abs(_dot(N, params["normal"][:, None]))
    elif family == "sphere":
        res, cos_n = _sphere_residuals(_components(P), _components(N), params["center"],
                                       params["radius"])
    else:
        res, cos_n = _cylinder_residuals(_components(P), _components(N), params["center"],
                                         params["axis"], params["radius"])
    return _inliers(res, cos_n, tau, cos_t).mean(axis=1)
