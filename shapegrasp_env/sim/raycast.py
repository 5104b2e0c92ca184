"""The depth sensor's ray model: which geoms its rays can hit, and casting rays at them.

``mj_multiRay`` costs per ray a few ns for every geom of the model, seen or not, and much
more for geoms near the camera or near the viewing direction's pole (MuJoCo culls by angular
bounding boxes); the robot's geoms made that most of the sensor's time. So the rays go to a
private model holding only the geoms the sensor can see, as static world geoms whose poses
are copied from the scene each frame, and each frame only the geoms in the view frustum stay
in the group the rays test (``RayModel.view``). Meshes are tested only by rays inside their
projected silhouette; height fields and SDFs stay in the scene's model, and rays inside their
image boxes are cast there. See docs/sensor.md.

Setup is linear in the size of the meshes (a 200k-triangle mesh sets up in well under a
second): nothing builds a vertices x faces table.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from shapegrasp_env.perception.camera import CameraIntrinsics
from shapegrasp_env.sim import sensor_jit
from shapegrasp_env.sim.object_spec import mesh_asset

NEAR_CLIP_M = 0.05  # bounding boxes are clipped here before projection (see RayModel.view)
_BOX_EDGES = np.array(
    [(a, b) for a in range(8) for b in range(8) if a < b and bin(a ^ b).count("1") == 1]
)
_WIDTH_DIRS = np.stack(
    [
        np.cos(np.linspace(0, np.pi, 16, endpoint=False)),
        np.sin(np.linspace(0, np.pi, 16, endpoint=False)),
    ]
)
_SIGNS = np.array([[(i >> k & 1) * 2 - 1 for k in range(3)] for i in range(8)], dtype=np.float64)
# Directions of the half-planes bounding a mesh's projected silhouette (never axis-parallel).
_SILHOUETTE_DIRS = np.stack(
    [np.cos((np.arange(32) + 0.5) * np.pi / 16), np.sin((np.arange(32) + 0.5) * np.pi / 16)]
)
_SILHOUETTE_MARGIN_PX = 1.5
_CHUNK = 1 << 22  # elements of a face x vertex block in the exact convexity check
_CLIMB_STEPS = 64  # hull-graph steps per face before the exact check (convex meshes: 1)


@dataclass(frozen=True)
class MeshShape:
    """What the sensor needs of a mesh: the radius of a ball inside it if it is convex (0 if
    not, or unknown) and the indices of its convex hull's vertices (its silhouette's)."""

    inradius: float
    hull_vertices: np.ndarray


@dataclass(frozen=True)
class HullGraph:
    """A mesh's convex hull as a graph: hull vertex ids (into the mesh's vertices) and, per
    hull vertex, its neighbours (local ids) ``neighbours[start[i] : start[i] + count[i]]``."""

    vertex_ids: np.ndarray
    start: np.ndarray
    count: np.ndarray
    neighbours: np.ndarray

    @classmethod
    def from_mujoco(cls, model: mujoco.MjModel, mesh_id: int) -> HullGraph | None:
        """The hull MuJoCo compiled for collisions (``mesh_graph``), None if it has none.
        Exact unless the mesh's ``maxhullvert`` capped it (nothing in this project sets one)."""
        adr = int(model.mesh_graphadr[mesh_id])
        if adr < 0:
            return None
        g = model.mesh_graph
        nv, nf = int(g[adr]), int(g[adr + 1])
        edge_adr = g[adr + 2 : adr + 2 + nv].astype(np.intp)
        ids = g[adr + 2 + nv : adr + 2 + 2 * nv].astype(np.intp)
        edges = g[adr + 2 + 2 * nv : adr + 2 + 3 * nv + 3 * nf]  # each list ends with -1
        ends = np.flatnonzero(edges == -1)
        count = ends[np.searchsorted(ends, edge_adr)] - edge_adr
        return cls(ids, edge_adr, count, edges.astype(np.intp))

    @classmethod
    def from_points(cls, vertices: np.ndarray) -> HullGraph | None:
        """The hull by Qhull; None if the points are flat or degenerate."""
        try:
            hull = ConvexHull(vertices)
        except (QhullError, ValueError):
            return None
        local = np.full(len(vertices), -1)
        local[hull.vertices] = np.arange(len(hull.vertices))
        tri = local[hull.simplices]
        pairs = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
        pairs = np.unique(np.concatenate([pairs, pairs[:, ::-1]]), axis=0)  # sorted by vertex
        count = np.bincount(pairs[:, 0], minlength=len(hull.vertices))
        start = np.concatenate([[0], np.cumsum(count)[:-1]])
        return cls(hull.vertices.astype(np.intp), start, count, pairs[:, 1])


def mesh_shape(vertices: np.ndarray, faces: np.ndarray, hull: HullGraph | None) -> MeshShape:
    """Convexity, inradius and hull vertices of a triangle mesh, linear in its size.

    Convex means every vertex on or behind every face plane (within 1e-6 of the extent); the
    inradius is then the distance from the vertex centroid to the nearest face plane. The
    farthest vertex along a face's normal is a hull vertex, found by climbing the hull's graph
    from one of the face's vertices (a linear function's local maximum on a convex polytope's
    graph is its maximum): in a convex mesh that vertex is already the highest, one step per
    face. Faces still climbing after ``_CLIMB_STEPS`` steps get the exact test against every
    hull vertex, in bounded blocks. ``hull``: the graph (None: flat or degenerate mesh).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.intp)
    if hull is None:  # flat or degenerate: no inner ball, all vertices count
        return MeshShape(0.0, np.arange(len(v)))
    not_convex = MeshShape(0.0, np.sort(hull.vertex_ids))
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    norm = np.sqrt(np.einsum("ij,ij->i", n, n))
    keep = norm > 1e-12
    if not keep.any():
        return not_convex
    f, n = f[keep], n[keep] / norm[keep, None]
    c = v.mean(axis=0)
    depth = np.einsum("ij,ij->i", n, v[f[:, 0]] - c)  # centroid-to-plane, signed
    n *= np.where(depth < 0, -1.0, 1.0)[:, None]  # orient every face outward
    depth = np.abs(depth)
    extent = float(np.ptp(v, axis=0).max())
    tol = 1e-6 * extent
    hv = v[hull.vertex_ids] - c
    local = np.full(len(v), -1)
    local[hull.vertex_ids] = np.arange(len(hull.vertex_ids))
    on_hull = local[f]  # (F, 3): each face vertex's hull id, -1 if inside
    cur = np.where(on_hull[:, 0] >= 0, on_hull[:, 0], np.maximum(on_hull.max(axis=1), 0))
    value = np.einsum("ij,ij->i", n, hv[cur])
    active = np.arange(len(f))
    for _ in range(_CLIMB_STEPS):
        if (value[active] > depth[active] + tol).any():
            return not_convex
        at = cur[active]
        k = hull.count[at]
        face = np.repeat(np.arange(active.size), k)
        first = np.cumsum(k) - k
        nb = hull.neighbours[np.repeat(hull.start[at], k) + np.arange(k.sum()) - first[face]]
        heights = np.einsum("ij,ij->i", n[active[face]], hv[nb])
        best = np.maximum.reduceat(heights, first)
        rising = best > value[active] + 1e-12 * extent
        if not rising.any():
            active = active[:0]
            break
        # the highest neighbour of each rising face (the last of equal ones)
        top = np.flatnonzero(heights == best[face])
        last = np.zeros(active.size, dtype=np.intp)
        last[face[top]] = top
        cur[active[rising]] = nb[last[rising]]
        value[active[rising]] = best[rising]
        active = active[rising]
    if (value > depth + tol).any():
        return not_convex
    step = max(1, _CHUNK // max(len(hv), 1))
    for i in range(0, active.size, step):  # faces still climbing: the exact test
        idx = active[i : i + step]
        if ((hv @ n[idx].T) - depth[idx][None, :]).max() > tol:
            return not_convex
    return MeshShape(float(depth.min()), not_convex.hull_vertices)


@dataclass(frozen=True)
class RayCall:
    """One ``mj_multiRay`` call as the sensor made it (``RayModel.log``), to replay it bare."""

    model: mujoco.MjModel
    data: mujoco.MjData
    origin: np.ndarray
    directions: np.ndarray  # (n, 3)
    geomgroup: np.ndarray
    exclude_body: int
    cutoff: float
    geom_groups: np.ndarray  # the model's geom_group at the call (the view culling)

    def replay(self) -> float:
        """Cast the same rays again with nothing around the call; its thread CPU seconds."""
        self.model.geom_group[:] = self.geom_groups
        n = len(self.directions)
        g, d, nrm = np.empty(n, dtype=np.int32), np.empty(n), np.empty(3 * n)
        vec = self.directions.ravel()
        c0 = time.thread_time()
        mujoco.mj_multiRay(
            self.model, self.data, self.origin, vec, self.geomgroup, 1, self.exclude_body,
            g, d, nrm, n, self.cutoff,
        )  # fmt: skip
        return time.thread_time() - c0


@dataclass(frozen=True)
class FrameView:
    """What the rays of one frame may see (from ``RayModel.view``).

    ``thin_rects``: pixel boxes [u0, u1) x [v0, v1) of visible geoms whose image may be
    thinner than the guard width; ``box_corners``: image points (2, N) of visible box geoms'
    corners; ``slow_mask`` / ``mesh_mask``: flat pixel masks (or None) of where height
    fields/SDFs and meshes may be seen.
    """

    thin_rects: list[tuple[int, int, int, int]]
    box_corners: np.ndarray
    slow_mask: np.ndarray | None
    mesh_mask: np.ndarray | None


class RayModel:
    """The geoms a depth camera can see, in a private model the rays are cast into."""

    def __init__(
        self,
        model: mujoco.MjModel,
        intrinsics: CameraIntrinsics,
        geomgroup: np.ndarray,
        exclude_body: int = -1,
        guard_px: float = 9.0,
    ) -> None:
        """``geomgroup``: (6,) 0/1 of the MuJoCo groups seen; ``exclude_body``: a body whose
        geoms are not seen (-1: none); ``guard_px``: geoms that may look thinner than this
        are reported in ``FrameView.thin_rects``."""
        self.model = model
        self.intrinsics = intrinsics
        self.geomgroup = np.asarray(geomgroup, dtype=np.uint8)
        self.exclude_body = exclude_body
        self.guard_px = guard_px
        group = model.geom_group
        seen = (group >= 0) & (group < 6)
        seen &= self.geomgroup[np.clip(group, 0, 5)].astype(bool)
        if exclude_body >= 0:
            seen &= model.geom_bodyid != exclude_body
        gt = model.geom_type
        T = mujoco.mjtGeom
        # Interpolation is allowed across faces of these (equal normals at four grid corners
        # imply one planar face for every convex shape; non-convex meshes are excluded).
        self.interpolable = gt != int(T.mjGEOM_HFIELD)
        size = model.geom_size
        inradius = np.zeros(model.ngeom)  # radius of a ball inside the geom (0: unknown)
        self._mesh_hull: dict[int, np.ndarray] = {}  # geom -> its mesh's hull vertices
        for i in np.flatnonzero(seen & (gt == int(T.mjGEOM_MESH))):
            mesh_id = int(model.geom_dataid[i])
            vert, face = self._mesh_arrays(mesh_id)
            hull = HullGraph.from_mujoco(model, mesh_id) or HullGraph.from_points(vert)
            shape = mesh_shape(vert, face, hull)
            inradius[i] = shape.inradius
            self.interpolable[i] = shape.inradius > 0
            self._mesh_hull[int(i)] = vert[shape.hull_vertices].astype(np.float64)
        for kind, r in (
            (T.mjGEOM_SPHERE, size[:, 0]),
            (T.mjGEOM_CAPSULE, size[:, 0]),
            (T.mjGEOM_CYLINDER, size[:, :2].min(axis=1)),
            (T.mjGEOM_ELLIPSOID, size.min(axis=1)),
        ):
            inradius = np.where(gt == int(kind), r, inradius)
        self._build(model, seen)
        self._candidates = np.flatnonzero(seen & (gt != int(T.mjGEOM_PLANE)))
        self._cand_box = gt[self._candidates] == int(T.mjGEOM_BOX)
        self._cand_inradius = inradius[self._candidates]
        self._cand_slow = self._slow[self._candidates]
        self._cand_mesh = gt[self._candidates] == int(T.mjGEOM_MESH)
        aabb = model.geom_aabb[self._candidates]  # the bounding boxes' corners, geom frame
        self._cand_local = aabb[:, None, :3] + aabb[:, None, 3:] * _SIGNS[None]  # (G, 8, 3)
        # for the compiled culling (sensor_jit.cull_view)
        kind = 1 * self._cand_box | 2 * self._cand_slow | 4 * self._cand_mesh
        self._cand_kind = kind.astype(np.uint8)
        self._cand_ray = self._ray_index[self._candidates]
        k = intrinsics
        self._view_consts = np.array(
            [k.fx, k.fy, k.cx, k.cy, k.width, k.height, k.cx + 0.5, k.width - 0.5 - k.cx,
             k.cy + 0.5, k.height - 0.5 - k.cy, min(k.fx, k.fy), guard_px, NEAR_CLIP_M],
            dtype=np.float64,
        )  # fmt: skip
        self._rect_buf = np.zeros((self._candidates.size, 4), dtype=np.int64)
        self._sel_buf = np.zeros(self._candidates.size, dtype=np.uint8)
        self._groups = np.ones(self._ray_model.ngeom, dtype=np.int32)
        self.log: list[RayCall] | None = None  # a list: every cast is appended (benchmarks)

    def _mesh_arrays(self, mesh_id: int) -> tuple[np.ndarray, np.ndarray]:
        m = self.model
        va, vn = m.mesh_vertadr[mesh_id], m.mesh_vertnum[mesh_id]
        fa, fn = m.mesh_faceadr[mesh_id], m.mesh_facenum[mesh_id]
        return m.mesh_vert[va : va + vn], m.mesh_face[fa : fa + fn]

    def _build(self, model: mujoco.MjModel, seen: np.ndarray) -> None:
        """Compile the private model. Meshes are copied as compiled (in their mesh frame);
        MuJoCo may move a mesh's frame again when compiling, so the offset it applies is
        undone per geom (``_offset_R``, ``_offset_t``)."""
        T = mujoco.mjtGeom
        kinds = {int(t) for t in (T.mjGEOM_PLANE, T.mjGEOM_SPHERE, T.mjGEOM_CAPSULE,
                                  T.mjGEOM_ELLIPSOID, T.mjGEOM_CYLINDER, T.mjGEOM_BOX,
                                  T.mjGEOM_MESH)}  # fmt: skip
        fast = seen & np.isin(model.geom_type, list(kinds))
        self._fast_ids = np.flatnonzero(fast)
        self._slow = seen & ~fast
        spec = mujoco.MjSpec()
        assets: dict[str, bytes] = {}
        for i in self._fast_ids:
            kw = dict(
                contype=0, conaffinity=0, group=0, type=mujoco.mjtGeom(int(model.geom_type[i]))
            )
            if model.geom_type[i] == int(T.mjGEOM_MESH):
                vert, face = self._mesh_arrays(int(model.geom_dataid[i]))
                file_name, content = mesh_asset(vert, face)  # MuJoCo caches it by content
                assets[file_name] = content
                spec.add_mesh(name=f"m{i}", file=file_name)
                kw["meshname"] = f"m{i}"
            else:
                kw["size"] = [float(v) for v in model.geom_size[i]]
            spec.worldbody.add_geom(**kw)
        spec.assets = assets
        if self._fast_ids.size == 0:  # an empty model still compiles; rays then hit nothing
            spec.worldbody.add_site()
        self._ray_model = rm = spec.compile()
        nf = self._fast_ids.size
        self._offset_R = np.zeros((nf, 3, 3))
        for j in range(nf):
            mujoco.mju_quat2Mat(self._offset_R[j].reshape(9), rm.geom_quat[j])
        self._offset_t = rm.geom_pos[:nf].copy()
        self._moved = np.flatnonzero(
            (np.abs(self._offset_t).max(1) > 0) | (np.abs(rm.geom_quat[:, 1:]).max(1) > 0)
        ) if nf else np.zeros(0, dtype=int)  # fmt: skip
        self._ray_index = np.full(model.ngeom, -1)
        self._ray_index[self._fast_ids] = np.arange(nf)
        self._planes = np.flatnonzero(model.geom_type[self._fast_ids] == int(T.mjGEOM_PLANE))
        self._ray_data = mujoco.MjData(rm)
        self._scene_id = np.concatenate([[-1], self._fast_ids]).astype(np.int32)  # ray id + 1
        self._group_plain = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
        self._group_mesh = np.array([1, 0, 1, 0, 0, 0], dtype=np.uint8)

    # ---------------------------------------------------------------- per frame
    def view(self, data: mujoco.MjData, p: np.ndarray, R: np.ndarray) -> FrameView:
        """Copy the geoms' poses from ``data`` and cull them to the view of the camera at
        ``p`` with rotation ``R`` (OpenCV camera to world); must precede ``cast``.

        With numba (``sensor_jit.ENABLED``) the culling after the corners' coordinates is
        one compiled pass (``sensor_jit.cull_view``), giving what the numpy code gives; the
        numpy code runs where it cannot tell (a decision within rounding of its threshold)."""
        self._sync(data)
        geoms = self._candidates
        if geoms.size == 0:
            self._ray_model.geom_group[:] = 0
            return FrameView([], np.zeros((2, 0)), None, None)
        world, cam = self._box_corners(data, p, R)
        if sensor_jit.ENABLED:
            frame = self._view_compiled(data, p, R, world, cam)
            if frame is not None:
                return frame
        return self._view_numpy(data, p, R, world, cam)

    def _box_corners(self, data, p, R) -> tuple[np.ndarray, np.ndarray]:
        """The candidates' bounding box corners (G, 8, 3) in world and camera coordinates."""
        geoms = self._candidates
        xmat = data.geom_xmat[geoms].reshape(-1, 3, 3)
        world = np.einsum("gij,gkj->gki", xmat, self._cand_local)
        world += data.geom_xpos[geoms][:, None, :]
        return world, (world - p) @ R  # camera coordinates (OpenCV)

    def _view_compiled(self, data, p, R, world, cam) -> FrameView | None:
        """``view``'s culling by ``sensor_jit.cull_view``; None where it could not decide."""
        geoms, sel, rect = self._candidates, self._sel_buf, self._rect_buf
        ok, corners, mesh_near = sensor_jit.cull_view(
            cam, world, np.asarray(p, dtype=np.float64), self._view_consts, _BOX_EDGES,
            _WIDTH_DIRS, self._cand_kind, self._cand_inradius, geoms, data.geom_xmat,
            data.geom_xpos, self.model.geom_size, self._cand_ray, self._planes, self._groups,
            rect, sel,
        )  # fmt: skip
        if not ok:
            return None
        self._ray_model.geom_group[:] = self._groups
        rects, slow, meshes = [], [], []
        for i in np.flatnonzero(sel).tolist():
            box, kind = tuple(rect[i].tolist()), sel[i]
            if kind & 1:
                rects.append(box)
            if kind & 2:
                slow.append(box)
            if kind & 4:
                meshes.append((int(geoms[i]), box))
        if mesh_near:  # a mesh right at the lens: every ray may hit it
            mesh_mask = np.ones(self.intrinsics.width * self.intrinsics.height, dtype=bool)
        else:
            mesh_mask = self._silhouette_mask(data, p, R, meshes)
        return FrameView(rects, corners, self._pixel_mask(slow), mesh_mask)

    def _view_numpy(self, data, p, R, world, cam) -> FrameView:
        """``view``'s culling in numpy, from the candidates' box corners in world and camera
        coordinates (G, 8, 3)."""
        geoms = self._candidates
        k = self.intrinsics
        width, height = k.width, k.height
        z = cam[..., 2]
        a, b = cam[:, _BOX_EDGES[:, 0]], cam[:, _BOX_EDGES[:, 1]]
        za, zb = a[..., 2], b[..., 2]
        crosses = (za - NEAR_CLIP_M) * (zb - NEAR_CLIP_M) < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(crosses, (NEAR_CLIP_M - za) / (zb - za), 0.0)
        clip_pts = a + t[..., None] * (b - a)
        pts = np.concatenate([cam, clip_pts], axis=1)
        valid = np.concatenate([z >= NEAR_CLIP_M, crosses], axis=1)
        zz = np.where(valid, np.maximum(pts[..., 2], NEAR_CLIP_M), 1.0)
        u = k.fx * pts[..., 0] / zz + k.cx
        v = k.fy * pts[..., 1] / zz + k.cy
        inf = np.inf
        u_lo, u_hi = np.where(valid, u, inf).min(1), np.where(valid, u, -inf).max(1)
        v_lo, v_hi = np.where(valid, v, inf).min(1), np.where(valid, v, -inf).max(1)
        on_image = valid.any(1) & (u_hi >= 0) & (u_lo <= width) & (v_hi >= 0) & (v_lo <= height)
        # Smallest image width (px), a lower bound per geom kind.
        proj = np.stack([u, v], axis=-1) @ _WIDTH_DIRS  # (G, P, 16)
        w_box = (
            np.where(valid[..., None], proj, -inf).max(1)
            - np.where(valid[..., None], proj, inf).min(1)
        ).min(1)
        z_far = np.where(valid, zz, 0.0).max(1)
        w_round = 2.0 * self._cand_inradius * min(k.fx, k.fy) / np.maximum(z_far, NEAR_CLIP_M)
        thin = on_image & (np.where(self._cand_box, w_box, w_round) < self.guard_px)
        rects, slow, meshes = [], [], []
        for i in np.flatnonzero(thin | (on_image & (self._cand_slow | self._cand_mesh))):
            u0 = int(max(np.floor(u_lo[i]) - 1, 0))
            u1 = int(min(np.ceil(u_hi[i]) + 2, width))
            v0 = int(max(np.floor(v_lo[i]) - 1, 0))
            v1 = int(min(np.ceil(v_hi[i]) + 2, height))
            if u0 < u1 and v0 < v1:
                if thin[i]:
                    rects.append((u0, u1, v0, v1))
                if self._cand_slow[i]:
                    slow.append((u0, u1, v0, v1))
                if self._cand_mesh[i]:
                    meshes.append((int(geoms[i]), (u0, u1, v0, v1)))
        # Only geoms in the view frustum stay in the ray model's group 0 this frame: geoms
        # beside or behind the camera would otherwise be tested by every ray (the wrist's
        # links subtend large angles from the camera, defeating MuJoCo's angular culling).
        groups = self._groups
        groups[:] = 1
        groups[self._planes] = 0
        near = (z > 0).any(1) & ~valid.any(1)  # within the clip distance: keep, conservatively
        # ... unless all 8 corners are beyond one side plane of the pixel rays' frustum
        # (u = -0.5 or W - 0.5, v likewise): e.g. the finger knuckles beside the lens.
        x, y = cam[..., 0], cam[..., 1]
        beyond = (
            ((k.fx * x + (k.cx + 0.5) * z) < 0).all(1)
            | (((width - 0.5 - k.cx) * z - k.fx * x) < 0).all(1)
            | ((k.fy * y + (k.cy + 0.5) * z) < 0).all(1)
            | (((height - 0.5 - k.cy) * z - k.fy * y) < 0).all(1)
        )
        in_view = (on_image | near) & ~beyond
        in_view &= ~self._hidden_behind_boxes(data, p, geoms, world, in_view)
        near &= ~beyond
        vis = self._ray_index[geoms[in_view]]
        groups[vis[vis >= 0]] = 0
        # Meshes go to group 2, which only rays inside their silhouettes see: MuJoCo's angular
        # culling fails for objects near the viewing direction's pole (top views), and every
        # ray would test every triangle.
        mesh_vis = self._ray_index[geoms[in_view & self._cand_mesh]]
        groups[mesh_vis[mesh_vis >= 0]] = 2
        self._ray_model.geom_group[:] = groups
        mesh_mask = self._silhouette_mask(data, p, R, meshes)
        if (near & self._cand_mesh).any():  # a mesh right at the lens: every ray may hit it
            mesh_mask = np.ones(width * height, dtype=bool)
        box_corner = valid[:, :8] & self._cand_box[:, None]
        uc, vc = u[:, :8][box_corner], v[:, :8][box_corner]
        inside = (uc >= 0) & (uc < width) & (vc >= 0) & (vc < height)
        corners = np.stack([uc[inside], vc[inside]])
        return FrameView(rects, corners, self._pixel_mask(slow), mesh_mask)

    def _hidden_behind_boxes(self, data, p, geoms, world, in_view) -> np.ndarray:
        """Per candidate: is it hidden behind a face of a box geom in view (table legs under
        the table top)? True when all 8 corners of its bounding box lie behind the plane of a
        box face the camera is in front of, and the rays from the camera to them all cross
        that plane inside the face: every ray to the geom then meets the box first (the
        corners' projection onto the face bounds the geom's, by convexity), so no pixel can
        see it and leaving it out of the rays' group changes no image."""
        hidden = np.zeros(geoms.size, dtype=bool)
        boxes = np.flatnonzero(in_view & self._cand_box)
        others = np.flatnonzero(in_view)
        if boxes.size == 0 or others.size < 2:
            return hidden
        ids = geoms[boxes]
        axes = data.geom_xmat[ids].reshape(-1, 3, 3)  # columns: the box's axes in world
        half = self.model.geom_size[ids]
        pos = data.geom_xpos[ids]
        toward = np.einsum("bia,bi->ba", axes, p - pos)  # camera, box frame
        pts = world[others]  # (G, 8, 3)
        rays = pts[None] - p  # (1, G, 8, 3): camera to corner
        mine = others[None, :] == boxes[:, None]  # a box does not hide itself
        for a in range(3):  # each box's face on the camera's side, normal to axis a
            front = np.abs(toward[:, a]) > half[:, a] + 1e-9  # camera outside the face plane
            if not front.any():
                continue  # no face hides anything
            side = np.where(toward[:, a] >= 0, 1.0, -1.0)
            normal = axes[:, :, a] * side[:, None]  # (B, 3)
            centre = pos + normal * half[:, a, None]
            depth = (
                np.einsum("bi,gki->bgk", normal, pts)
                - np.einsum("bi,bi->b", normal, centre)[:, None, None]
            )  # (B, G, 8): < 0 behind the face plane
            height = np.einsum("bi,bi->b", normal, p - centre)  # > 0: camera in front
            with np.errstate(divide="ignore", invalid="ignore"):  # NaN: not inside, kept
                t = height[:, None, None] / (height[:, None, None] - depth)  # ray parameter
                cross = p + t[..., None] * rays  # (B, G, 8, 3) on the face plane
                rel = cross - centre[:, None, None, :]
                b1, b2 = (x for x in range(3) if x != a)
                inside = self._within(rel, axes[:, :, b1], half[:, b1])
                inside &= self._within(rel, axes[:, :, b2], half[:, b2])
            behind = (depth < -1e-9).all(2) & inside.all(2) & front[:, None]
            hidden[others] |= (behind & ~mine).any(0)
        return hidden

    @staticmethod
    def _within(rel: np.ndarray, axis: np.ndarray, half: np.ndarray) -> np.ndarray:
        """(B, G, 8) points ``rel`` (from each box's face centre) within the face's half
        extent ``half`` (B,) along its in-plane ``axis`` (B, 3), less a relative 1e-9."""
        along = np.einsum("bgki,bi->bgk", rel, axis)
        return np.abs(along) < half[:, None, None] * (1 - 1e-9)

    def _sync(self, data: mujoco.MjData) -> None:
        """Copy the seen geoms' world poses into the ray model's data."""
        rd, ids = self._ray_data, self._fast_ids
        rd.geom_xpos[:] = data.geom_xpos[ids]
        rd.geom_xmat[:] = data.geom_xmat[ids]
        for j in self._moved:
            R = data.geom_xmat[ids[j]].reshape(3, 3)
            rd.geom_xpos[j] = data.geom_xpos[ids[j]] + R @ self._offset_t[j]
            rd.geom_xmat[j] = (R @ self._offset_R[j]).ravel()

    def _silhouette_mask(self, data, p, R, meshes) -> np.ndarray | None:
        """Flat pixel mask of where the given meshes [(geom, image box)] may be seen: within
        the box, the polygon bounding their projected hull vertices in 32 directions, 1.5 px
        out (the box itself when a vertex is behind the near clip distance). None if no mesh
        is in view. Cost: linear in the hull's vertices."""
        if not meshes:
            return None
        k = self.intrinsics
        width, height = k.width, k.height
        mask = np.zeros((height, width), dtype=bool)
        d0, d1 = _SILHOUETTE_DIRS
        right, left = d0 > 0, d0 < 0  # no direction is vertical
        for gi, (u0, u1, v0, v1) in meshes:
            Rg = data.geom_xmat[gi].reshape(3, 3)
            cam = (data.geom_xpos[gi] + self._mesh_hull[gi] @ Rg.T - p) @ R
            if cam[:, 2].min() < NEAR_CLIP_M:
                mask[v0:v1, u0:u1] = True
                continue
            uv = np.column_stack(
                [k.fx * cam[:, 0] / cam[:, 2] + k.cx, k.fy * cam[:, 1] / cam[:, 2] + k.cy]
            )
            support = (uv @ _SILHOUETTE_DIRS).max(axis=0) + _SILHOUETTE_MARGIN_PX
            if sensor_jit.ENABLED:
                sensor_jit.fill_silhouette(mask, support, _SILHOUETTE_DIRS, u0, u1, v0, v1)
                continue
            rows = np.arange(v0, v1, dtype=np.float64)[:, None]
            bound = (support[None, :] - d1[None, :] * rows) / d0[None, :]  # u at each line
            lo = bound[:, left].max(axis=1)  # d0 < 0: u >= bound
            hi = bound[:, right].min(axis=1)
            cols = np.arange(u0, u1, dtype=np.float64)[None, :]
            mask[v0:v1, u0:u1] |= (cols >= lo[:, None]) & (cols <= hi[:, None])
        return mask.ravel()

    def _pixel_mask(self, rects) -> np.ndarray | None:
        """Flat pixel mask of the union of [u0, u1) x [v0, v1) boxes, or None if none."""
        if not rects:
            return None
        mask = np.zeros((self.intrinsics.height, self.intrinsics.width), dtype=bool)
        for u0, u1, v0, v1 in rects:
            mask[v0:v1, u0:u1] = True
        return mask.ravel()

    def cast(
        self,
        data: mujoco.MjData,
        p: np.ndarray,
        vec: np.ndarray,
        pix: np.ndarray,
        view: FrameView,
        cutoff: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cast rays ``vec`` (n, 3, world, C-contiguous) from ``p`` for pixels ``pix``: ray
        parameter (-1 = no hit within ``cutoff``), scene geom ids (-1), world normals (n, 3).

        Rays go to the private model (meshes seen only by pixels in ``view.mesh_mask``),
        except those of pixels in ``view.slow_mask``, which go to the scene's model.
        """
        n = pix.size
        d, g, nrm = np.empty(n), np.empty(n, dtype=np.int32), np.empty((n, 3))
        if n == 0:
            return d, g, nrm
        slow = view.slow_mask[pix] if view.slow_mask is not None else None
        if slow is not None and slow.any():
            idx = np.flatnonzero(slow)
            d2, g2, n2 = (
                np.empty(idx.size),
                np.empty(idx.size, dtype=np.int32),
                np.empty((idx.size, 3)),
            )
            self._multi_ray(
                self.model, data, p, np.take(vec, idx, axis=0), self.geomgroup,
                self.exclude_body, g2, d2, n2, cutoff,
            )  # fmt: skip
            d[idx], g[idx], nrm[idx] = d2, g2, n2
            fast = np.flatnonzero(~slow)
            if fast.size:
                d[fast], g[fast], nrm[fast] = self._cast_private(
                    p, np.take(vec, fast, axis=0), pix[fast], view.mesh_mask, cutoff
                )
            return d, g, nrm
        return self._cast_private(p, vec, pix, view.mesh_mask, cutoff)

    def _cast_private(self, p, vec, pix, mesh_mask, cutoff):
        n = pix.size
        d, g, nrm = np.empty(n), np.empty(n, dtype=np.int32), np.empty((n, 3))
        if mesh_mask is None:
            self._ray(p, vec, self._group_plain, g, d, nrm, cutoff)
        else:
            in_mesh = mesh_mask[pix]
            for sel, groups in ((~in_mesh, self._group_plain), (in_mesh, self._group_mesh)):
                idx = np.flatnonzero(sel)
                if idx.size:
                    gg, dd, nn = (
                        np.empty(idx.size, dtype=np.int32),
                        np.empty(idx.size),
                        np.empty((idx.size, 3)),
                    )
                    self._ray(p, np.take(vec, idx, axis=0), groups, gg, dd, nn, cutoff)
                    g[idx], d[idx], nrm[idx] = gg, dd, nn
        return d, self._scene_id[g + 1], nrm

    def _ray(self, p, vec, groups, g, d, nrm, cutoff) -> None:
        self._multi_ray(self._ray_model, self._ray_data, p, vec, groups, -1, g, d, nrm, cutoff)

    def _multi_ray(self, model, data, p, vec, groups, exclude, g, d, nrm, cutoff) -> None:
        """The one place rays are cast (static geoms included: ``flg_static=1``)."""
        if self.log is not None:
            self.log.append(RayCall(model, data, p.copy(), vec.copy(), groups.copy(), exclude,
                                    cutoff, model.geom_group.copy()))  # fmt: skip
        mujoco.mj_multiRay(
            model, data, p, vec.ravel(), groups, 1, exclude, g, d, nrm.ravel(), vec.shape[0], cutoff
        )
