"""The wrist depth sensor: an Asus Xtion rendered by ray casting, with its noise.

No GPU or OpenGL context is needed: depth comes from ``mujoco.mj_multiRay`` against the
scene's collision geoms (what the fingers can touch is what the sensor sees), then the
structured-light noise model of :mod:`shapegrasp_env.sim.noise` is applied.

Speed (5 ms per 320 x 240 frame with the robot in the scene; casting every pixel through the
scene's model took ~15 ms), without changing the image:

- rays go to a private model holding only the primitive geoms the sensor can see, and each
  frame only those in the view frustum (MuJoCo's cost per ray grows with every geom of the
  model and with geoms near the camera); rays inside a mesh geom's image box go to the full
  model (meshes are not copied: MuJoCo re-centres them when compiling);
- coarse-to-fine: every ``coarse_stride``-th pixel (and the last row and column) is cast
  first; a grid cell whose four corners hit the same geom with the same normal is one planar
  face, where inverse depth is affine in the pixel coordinates, so it is interpolated
  exactly; every other cell is cast in full;
- cells are cast in full where something could hide between grid samples: inside the image
  box of every geom that may look thinner than two grid steps, and around the image of every
  box corner (a silhouette corner can poke into a cell between its grid corners).

``coarse_stride=1`` casts every pixel. See docs/sensor.md for the argument and its limits.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from shapegrasp_env.perception.camera import CameraIntrinsics
from shapegrasp_env.sim.camera_frames import camera_pose_opencv
from shapegrasp_env.sim.noise import NoiseParams, apply_noise

_NEAR_CLIP_M = 0.05  # bounding boxes are clipped here before projection (see _thin_geoms)
_BOX_EDGES = np.array(
    [(a, b) for a in range(8) for b in range(8) if a < b and bin(a ^ b).count("1") == 1]
)
_NORMAL_KEY = np.array([0.5773502691896258, 0.2113248654051871, 0.7886751345948129])
_WIDTH_DIRS = np.stack(
    [
        np.cos(np.linspace(0, np.pi, 16, endpoint=False)),
        np.sin(np.linspace(0, np.pi, 16, endpoint=False)),
    ]
)
_NEIGHBOURS = np.array([(dv, du) for dv in (-1, 0, 1) for du in (-1, 0, 1)]).T  # 3x3 cells
_SIGNS = np.array([[(i >> k & 1) * 2 - 1 for k in range(3)] for i in range(8)], dtype=np.float64)


def _convex_mesh_inradius(model: mujoco.MjModel, mesh_id: int) -> float:
    """Distance from a mesh's vertex centroid to its nearest face plane if the mesh is
    convex (every vertex on or behind every face plane), else 0."""
    va, vn = model.mesh_vertadr[mesh_id], model.mesh_vertnum[mesh_id]
    fa, fn = model.mesh_faceadr[mesh_id], model.mesh_facenum[mesh_id]
    v = model.mesh_vert[va : va + vn].astype(np.float64)
    f = model.mesh_face[fa : fa + fn]
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    norm = np.linalg.norm(n, axis=1)
    keep = norm > 1e-12
    if not keep.any():
        return 0.0
    n = n[keep] / norm[keep, None]
    c = v.mean(axis=0)
    depth = np.einsum("ij,ij->i", n, v[f[keep, 0]] - c)  # centroid-to-plane, signed
    n = n * np.where(depth < 0, -1.0, 1.0)[:, None]  # orient every face outward
    depth = np.abs(depth)
    beyond = (v - c) @ n.T - depth[None, :]  # > 0: a vertex in front of a face plane
    if beyond.max() > 1e-6 * float(np.ptp(v, axis=0).max()):
        return 0.0
    return float(depth.min())


@dataclass(frozen=True)
class SensorConfig:
    """The depth sensor; defaults are the Asus Xtion Pro Live as the paper used it."""

    width: int = 320  # the paper's resolution
    height: int = 240
    fov_x_deg: float = 58.0  # Xtion spec (hardware.md)
    fov_y_deg: float = 45.0
    min_range: float = 0.5  # spec says 0.8 m; in practice readings from ~0.5 m (hardware.md)
    max_range: float = 3.5  # Xtion spec
    noise: bool = True
    baseline_m: float = 0.075  # projector-IR camera baseline (hardware.md, ISPRS paper)
    noise_params: NoiseParams = field(default_factory=NoiseParams)
    coarse_stride: int = 4  # 1 = cast every pixel (see module docstring)
    geom_groups: tuple[int, ...] | None = None  # None: every group holding a collision geom
    exclude_camera_body: bool = True  # do not see the housing the camera sits in

    def __post_init__(self) -> None:
        if self.width < 2 or self.height < 2:
            raise ValueError(f"sensor size must be at least 2x2, got {self.width}x{self.height}")
        for name in ("fov_x_deg", "fov_y_deg"):
            if not 0.0 < getattr(self, name) < 180.0:
                raise ValueError(f"{name} must be in (0, 180), got {getattr(self, name)}")
        if not 0.0 <= self.min_range < self.max_range:
            raise ValueError(
                f"need 0 <= min_range < max_range, got {self.min_range}, {self.max_range}"
            )
        if self.baseline_m <= 0:
            raise ValueError(f"baseline_m must be positive, got {self.baseline_m}")
        if self.coarse_stride < 1:
            raise ValueError(f"coarse_stride must be >= 1, got {self.coarse_stride}")
        if self.geom_groups is not None and any(not 0 <= g < 6 for g in self.geom_groups):
            raise ValueError(f"geom_groups must be MuJoCo groups 0-5, got {self.geom_groups}")

    def intrinsics(self) -> CameraIntrinsics:
        """Pinhole intrinsics of this sensor (principal point at the image centre)."""
        return CameraIntrinsics.from_fov(self.width, self.height, self.fov_x_deg, self.fov_y_deg)


@dataclass(frozen=True)
class DepthFrame:
    """One depth image: z-depth along the optical axis (m, float32, 0 = no reading)."""

    depth: np.ndarray
    intrinsics: CameraIntrinsics
    world_T_camera: np.ndarray  # 4x4, OpenCV convention (x right, y down, z forward)


@dataclass(frozen=True)
class IdealDepth:
    """Noise-free ray-cast result: z-depth (0 = no hit), hit geom ids, |cos incidence|."""

    depth: np.ndarray
    geom_id: np.ndarray
    cos_incidence: np.ndarray
    rays_cast: int


class DepthSensor:
    """Renders depth frames of a MuJoCo scene from a camera pose by ray casting."""

    def __init__(
        self,
        model: mujoco.MjModel,
        config: SensorConfig | None = None,
        camera: str | None = "wrist_depth",
    ) -> None:
        self.model = model
        self.config = config or SensorConfig()
        self.intrinsics = self.config.intrinsics()
        self.camera_id = -1
        self._exclude_body = -1
        if camera is not None:
            self.camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if self.camera_id < 0:
                names = [model.camera(i).name for i in range(model.ncam)]
                raise ValueError(f"no camera named {camera!r} in the model; cameras: {names}")
            if self.config.exclude_camera_body:
                self._exclude_body = int(model.cam_bodyid[self.camera_id])
        self._geomgroup = self._groups(model)
        self._prepare_geoms(model)
        self._prepare_pixels()

    # ---------------------------------------------------------------- setup (once)
    def _groups(self, model: mujoco.MjModel) -> np.ndarray:
        groups = self.config.geom_groups
        if groups is None:
            collides = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
            groups = tuple(sorted({int(g) for g in model.geom_group[collides] if 0 <= g < 6}))
        mask = np.zeros(6, dtype=np.uint8)
        mask[list(groups)] = 1
        return mask

    def _prepare_geoms(self, model: mujoco.MjModel) -> None:
        """Which geoms the rays can hit, and how thin each can look (for the forced boxes)."""
        group = model.geom_group
        seen = (group >= 0) & (group < 6)
        seen &= self._geomgroup[np.clip(group, 0, 5)].astype(bool)
        if self._exclude_body >= 0:
            seen &= model.geom_bodyid != self._exclude_body
        gt = model.geom_type
        T = mujoco.mjtGeom
        # Interpolation is allowed across faces of these (equal normals at four grid corners
        # imply one planar face for every convex shape; non-convex meshes are excluded).
        self._geom_interp = gt != int(T.mjGEOM_HFIELD)
        size = model.geom_size
        inradius = np.zeros(model.ngeom)  # radius of a ball inside the geom (0: unknown)
        for i in np.flatnonzero(gt == int(T.mjGEOM_MESH)):
            inradius[i] = _convex_mesh_inradius(model, int(model.geom_dataid[i]))
            self._geom_interp[i] = inradius[i] > 0
        for kind, r in (
            (T.mjGEOM_SPHERE, size[:, 0]),
            (T.mjGEOM_CAPSULE, size[:, 0]),
            (T.mjGEOM_CYLINDER, size[:, :2].min(axis=1)),
            (T.mjGEOM_ELLIPSOID, size.min(axis=1)),
        ):
            inradius = np.where(gt == int(kind), r, inradius)
        self._build_ray_model(model, seen)
        self._candidates = np.flatnonzero(seen & (gt != int(T.mjGEOM_PLANE)))
        self._cand_box = gt[self._candidates] == int(T.mjGEOM_BOX)
        self._cand_inradius = inradius[self._candidates]
        self._cand_slow = self._slow[self._candidates]
        self._cand_mesh = gt[self._candidates] == int(T.mjGEOM_MESH)

    def _build_ray_model(self, model: mujoco.MjModel, seen: np.ndarray) -> None:
        """A private model holding only the geoms the sensor can see, as static world geoms.

        ``mj_multiRay`` costs per ray a few ns for every geom of the model, seen or not, and
        much more for geoms near the camera; the robot's geoms made that most of the sensor's
        time. Each frame the geoms' world poses are copied from the scene's data into this
        model's data. Meshes are copied as compiled (in their mesh frame); MuJoCo may move a
        mesh's frame again when compiling, so the offset it applies is undone per geom
        (``_ray_offset``). Height fields and SDFs stay in the full model: rays that can
        reach them (inside their image boxes) are cast there.
        """
        T = mujoco.mjtGeom
        kinds = {int(t) for t in (T.mjGEOM_PLANE, T.mjGEOM_SPHERE, T.mjGEOM_CAPSULE,
                                  T.mjGEOM_ELLIPSOID, T.mjGEOM_CYLINDER, T.mjGEOM_BOX,
                                  T.mjGEOM_MESH)}  # fmt: skip
        fast = seen & np.isin(model.geom_type, list(kinds))
        self._fast_ids = np.flatnonzero(fast)
        self._slow = seen & ~fast
        spec = mujoco.MjSpec()
        for i in self._fast_ids:
            kw = dict(
                contype=0, conaffinity=0, group=0, type=mujoco.mjtGeom(int(model.geom_type[i]))
            )
            if model.geom_type[i] == int(T.mjGEOM_MESH):
                mid = int(model.geom_dataid[i])
                va, vn = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
                fa, fn = model.mesh_faceadr[mid], model.mesh_facenum[mid]
                mesh = spec.add_mesh(name=f"m{i}")
                mesh.uservert = model.mesh_vert[va : va + vn].ravel().tolist()
                mesh.userface = model.mesh_face[fa : fa + fn].ravel().tolist()
                kw["meshname"] = f"m{i}"
            else:
                kw["size"] = [float(v) for v in model.geom_size[i]]
            spec.worldbody.add_geom(**kw)
        if self._fast_ids.size == 0:  # an empty model still compiles; rays then hit nothing
            spec.worldbody.add_site()
        self._ray_model = spec.compile()
        rm = self._ray_model
        # Frame the ray model's geom uses, relative to the frame of the scene's geom.
        self._ray_offset_R = np.zeros((self._fast_ids.size, 3, 3))
        for j in range(self._fast_ids.size):
            mujoco.mju_quat2Mat(self._ray_offset_R[j].reshape(9), rm.geom_quat[j])
        self._ray_offset_t = rm.geom_pos[: self._fast_ids.size].copy()
        self._ray_moved = np.flatnonzero(
            (np.abs(self._ray_offset_t).max(1) > 0) | (np.abs(rm.geom_quat[:, 1:]).max(1) > 0)
        ) if self._fast_ids.size else np.zeros(0, dtype=int)  # fmt: skip
        self._ray_index = np.full(model.ngeom, -1)
        self._ray_index[self._fast_ids] = np.arange(self._fast_ids.size)
        self._ray_planes = np.flatnonzero(model.geom_type[self._fast_ids] == int(T.mjGEOM_PLANE))
        self._ray_data = mujoco.MjData(rm)
        self._ray_geomgroup = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
        self._mesh_verts: dict[int, np.ndarray] = {}
        self._mesh_geomgroup = np.array([1, 0, 1, 0, 0, 0], dtype=np.uint8)

    def _sync_ray_model(self, data: mujoco.MjData) -> None:
        """Copy the seen geoms' world poses into the ray model's data."""
        rd = self._ray_data
        rd.geom_xpos[:] = data.geom_xpos[self._fast_ids]
        rd.geom_xmat[:] = data.geom_xmat[self._fast_ids]
        for j in self._ray_moved:
            R = data.geom_xmat[self._fast_ids[j]].reshape(3, 3)
            rd.geom_xpos[j] = data.geom_xpos[self._fast_ids[j]] + R @ self._ray_offset_t[j]
            rd.geom_xmat[j] = (R @ self._ray_offset_R[j]).ravel()

    def _prepare_pixels(self) -> None:
        cfg, k = self.config, self.intrinsics
        W, H, s = cfg.width, cfg.height, cfg.coarse_stride
        rays = k.pixel_rays().reshape(-1, 3)  # z = 1: ray parameter = z-depth
        self._rays = rays
        self._rx, self._ry = rays[:, 0].astype(np.float32), rays[:, 1].astype(np.float32)
        self._rinv = (1.0 / np.linalg.norm(rays, axis=1)).astype(np.float32)
        self._interp = s > 1
        if not self._interp:
            return
        # Grid lines every s pixels and at the last row/column; tiles are the pixels from one
        # grid line up to (not including) the next, the last tile including the image border.
        cols = np.union1d(np.arange(0, W, s), [W - 1])
        rows = np.union1d(np.arange(0, H, s), [H - 1])
        wc, hc = len(cols), len(rows)
        self._hc, self._wc = hc, wc
        self._corner_pix = (rows[:, None] * W + cols[None, :]).ravel()  # row-major grid
        self._corner_rays = rays[self._corner_pix]
        self._bj = np.minimum(np.searchsorted(cols, np.arange(W), "right") - 1, wc - 2)
        self._bi = np.minimum(np.searchsorted(rows, np.arange(H), "right") - 1, hc - 2)
        self._wu1 = ((np.arange(W) - cols[self._bj]) / np.diff(cols)[self._bj]).astype(np.float32)
        self._wu0 = 1.0 - self._wu1
        self._wv1 = ((np.arange(H) - rows[self._bi]) / np.diff(rows)[self._bi]).astype(np.float32)
        self._wv0 = 1.0 - self._wv1
        self._c00 = (self._bi[:, None] * wc + self._bj[None, :]).ravel()
        # Pixels of each tile (padded by repetition to equal length), grid pixels left out.
        is_grid = np.zeros(H * W, dtype=bool)
        is_grid[self._corner_pix] = True
        tile = (self._bi[:, None] * (wc - 1) + self._bj[None, :]).ravel()
        order = np.argsort(tile, kind="stable")
        counts = np.bincount(tile, minlength=(hc - 1) * (wc - 1))
        width = counts.max()
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        slot = np.arange(width)[None, :]
        take = starts[:, None] + np.minimum(slot, counts[:, None] - 1)
        tiles = order[take]  # (tiles, width) pixel indices
        self._tile_pix = np.where(is_grid[tiles], -1, tiles)

    # ---------------------------------------------------------------- per frame
    def capture(
        self,
        data: mujoco.MjData,
        rng: np.random.Generator,
        world_T_camera: np.ndarray | None = None,
    ) -> DepthFrame:
        """A depth frame from the camera's current pose or from ``world_T_camera`` (OpenCV).

        ``data`` must have current kinematics (after ``mj_forward`` or ``mj_step``).
        """
        pose = self._pose(data, world_T_camera)
        ideal = self.render_ideal(data, pose)
        cfg = self.config
        if cfg.noise:
            depth = apply_noise(
                cfg.noise_params,
                ideal.depth,
                ideal.cos_incidence,
                rng,
                self.intrinsics.fx,
                cfg.baseline_m,
                cfg.min_range,
                cfg.max_range,
            )
        else:
            d = ideal.depth
            depth = np.where((d >= cfg.min_range) & (d <= cfg.max_range), d, 0.0).astype(np.float32)
        return DepthFrame(depth=depth, intrinsics=self.intrinsics, world_T_camera=pose)

    def _pose(self, data: mujoco.MjData, world_T_camera: np.ndarray | None) -> np.ndarray:
        if world_T_camera is None:
            if self.camera_id < 0:
                raise ValueError("this sensor has no MuJoCo camera; pass world_T_camera")
            return camera_pose_opencv(data, self.camera_id)
        pose = np.asarray(world_T_camera, dtype=np.float64)
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise ValueError(f"world_T_camera must be a finite 4x4 matrix, got shape {pose.shape}")
        R = pose[:3, :3]
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise ValueError("world_T_camera's rotation is not a proper rotation matrix")
        return pose.copy()

    def render_ideal(self, data: mujoco.MjData, world_T_camera: np.ndarray) -> IdealDepth:
        """Noise-free z-depth (m, 0 = no hit within max range) seen from ``world_T_camera``."""
        cfg = self.config
        R, p = world_T_camera[:3, :3], np.ascontiguousarray(world_T_camera[:3, 3])
        n = cfg.width * cfg.height
        self._sync_ray_model(data)
        # Rays are cast at z-depth up to max_range; the image corner's ray is the longest.
        cutoff = cfg.max_range * float(np.linalg.norm(self._rays[0]))
        if not self._interp:
            _, _, slow_mask, mesh_mask = self._thin_geoms(data, p, R)
            dist, gid, nrm = self._cast(data, p, R, np.arange(n), cutoff, slow_mask, mesh_mask)
            nrm = tuple(np.ascontiguousarray(c, dtype=np.float32) for c in (nrm @ R).T)
            cast = n
        else:
            dist, gid, nrm, cast = self._coarse_to_fine(data, p, R, cutoff)
        miss = (dist <= 0) | (dist > cfg.max_range)
        depth = dist.astype(np.float32)
        depth[miss] = 0.0
        gid[miss] = -1
        cos_inc = np.abs(nrm[0] * self._rx + nrm[1] * self._ry + nrm[2]) * self._rinv
        H, W = cfg.height, cfg.width
        return IdealDepth(depth.reshape(H, W), gid.reshape(H, W), cos_inc.reshape(H, W), cast)

    def _coarse_to_fine(self, data, p, R, cutoff):
        corners = self._corner_pix
        rects, corners_uv, slow_mask, mesh_mask = self._thin_geoms(data, p, R)
        cd, cg, cn = self._cast(data, p, R, corners, cutoff, slow_mask, mesh_mask)
        hc, wc = self._hc, self._wc
        g = cg.reshape(hc, wc)
        key = (cn @ _NORMAL_KEY).reshape(hc, wc)  # equal normals <=> equal keys (generic key)
        g00, k00 = g[:-1, :-1], key[:-1, :-1]
        uniform = (g00 == g[:-1, 1:]) & (g00 == g[1:, :-1]) & (g00 == g[1:, 1:])
        uniform &= np.abs(k00 - key[:-1, 1:]) < 1e-7
        uniform &= np.abs(k00 - key[1:, :-1]) < 1e-7
        uniform &= np.abs(k00 - key[1:, 1:]) < 1e-7
        uniform &= np.where(g00 >= 0, self._geom_interp[np.maximum(g00, 0)], True)
        # Blocks around the image of a box corner are cast too: a silhouette corner can poke
        # into a block between its four grid corners (smooth silhouettes only by < s^2/8r px).
        if corners_uv.size:
            W, H = self.config.width, self.config.height
            bu = self._bj[np.clip(corners_uv[0].astype(np.intp), 0, W - 1)]
            bv = self._bi[np.clip(corners_uv[1].astype(np.intp), 0, H - 1)]
            rows = np.clip(bv[:, None] + _NEIGHBOURS[0], 0, hc - 2)
            cols = np.clip(bu[:, None] + _NEIGHBOURS[1], 0, wc - 2)
            uniform[rows, cols] = False
        self._mark_rects(uniform, rects)
        need = self._tile_pix[~uniform.ravel()].ravel()
        need = need[need >= 0]  # (a few repeats in padded border tiles are harmless)
        nd, ng, nn = self._cast(data, p, R, need, cutoff, slow_mask, mesh_mask)

        # Interpolate inverse depth everywhere (separably), then overwrite what was cast.
        f32 = np.float32
        inv = np.zeros(cd.shape, dtype=f32)
        np.divide(f32(1.0), cd, out=inv, where=cd > 0, casting="unsafe")
        inv = inv.reshape(hc, wc)
        rows = inv[:, self._bj] * self._wu0 + inv[:, self._bj + 1] * self._wu1
        inv_full = (
            rows[self._bi] * self._wv0[:, None] + rows[self._bi + 1] * self._wv1[:, None]
        ).ravel()
        c00 = self._c00
        gid = cg[c00]
        dist = np.full(inv_full.shape, -1.0, dtype=f32)
        np.divide(f32(1.0), inv_full, out=dist, where=(inv_full > 0) & (gid >= 0))
        dist[corners], gid[corners] = cd, cg
        dist[need], gid[need] = nd, ng
        # Normals in the camera frame, one contiguous array per axis (fast gathers).
        cn_cam, nn_cam = (cn @ R).T.astype(f32), (nn @ R).T.astype(f32)
        nrm = []
        for axis in range(3):
            col = cn_cam[axis][c00]
            col[corners] = cn_cam[axis]
            col[need] = nn_cam[axis]
            nrm.append(col)
        return dist, gid, nrm, corners.size + need.size

    def _cast(self, data, p, R, pix, cutoff, slow_mask=None, mesh_mask=None):
        """Cast the rays of pixels ``pix``; return z-depth (-1 = none), geom ids, world normals.

        Rays go to the private ray model (meshes seen only by pixels in ``mesh_mask``),
        except those of pixels in ``slow_mask`` (height fields, SDFs), which go to the full
        model.
        """
        d = np.empty(pix.size)
        g = np.empty(pix.size, dtype=np.int32)
        nrm = np.empty((pix.size, 3))
        if pix.size == 0:
            return d, g, nrm
        rays = self._corner_rays if pix is getattr(self, "_corner_pix", None) else self._rays[pix]
        vec = np.ascontiguousarray(rays @ R.T)
        slow = slow_mask[pix] if slow_mask is not None else np.zeros(pix.size, dtype=bool)
        if slow.any():
            idx = np.flatnonzero(slow)
            d2, g2, n2 = (
                np.empty(idx.size),
                np.empty(idx.size, dtype=np.int32),
                np.empty((idx.size, 3)),
            )
            v2 = np.ascontiguousarray(vec[idx])
            mujoco.mj_multiRay(
                self.model, data, p, v2.ravel(), self._geomgroup, 1, self._exclude_body,
                g2, d2, n2.ravel(), idx.size, cutoff,
            )  # fmt: skip
            d[idx], g[idx], nrm[idx] = d2, g2, n2
            fast = np.flatnonzero(~slow)
            if fast.size == 0:
                return d, g, nrm
            vec = np.ascontiguousarray(vec[fast])
        else:
            fast = None
        nf = vec.shape[0]
        d1, g1, n1 = np.empty(nf), np.empty(nf, dtype=np.int32), np.empty((nf, 3))
        if mesh_mask is None:
            self._ray(p, vec, self._ray_geomgroup, g1, d1, n1, cutoff)
        else:
            in_mesh = mesh_mask[pix if fast is None else pix[fast]]
            for sel, groups in ((~in_mesh, self._ray_geomgroup), (in_mesh, self._mesh_geomgroup)):
                idx = np.flatnonzero(sel)
                if idx.size:
                    gg, dd, nn = (
                        np.empty(idx.size, dtype=np.int32),
                        np.empty(idx.size),
                        np.empty((idx.size, 3)),
                    )
                    self._ray(p, np.ascontiguousarray(vec[idx]), groups, gg, dd, nn, cutoff)
                    g1[idx], d1[idx], n1[idx] = gg, dd, nn
        g1 = np.where(g1 >= 0, self._fast_ids[np.maximum(g1, 0)], -1).astype(np.int32)
        if fast is None:
            return d1, g1, n1
        d[fast], g[fast], nrm[fast] = d1, g1, n1
        return d, g, nrm

    def _ray(self, p, vec, groups, g, d, nrm, cutoff) -> None:
        mujoco.mj_multiRay(
            self._ray_model, self._ray_data, p, vec.ravel(), groups, 1, -1,
            g, d, nrm.ravel(), vec.shape[0], cutoff,
        )  # fmt: skip

    def _mark_rects(self, uniform: np.ndarray, rects) -> None:
        """Tiles touching the given [u0, u1) x [v0, v1) pixel boxes are not uniform."""
        W, H = self.config.width, self.config.height
        for u0, u1, v0, v1 in rects:
            i0, i1 = self._bi[max(v0 - 1, 0)], self._bi[min(v1, H - 1)]
            j0, j1 = self._bj[max(u0 - 1, 0)], self._bj[min(u1, W - 1)]
            uniform[i0 : i1 + 1, j0 : j1 + 1] = False

    def _thin_geoms(self, data, p, R):
        """Pixel boxes [u0, u1) x [v0, v1) of visible geoms whose image may be thinner than
        two grid steps (boxes: the smallest width of their projected corners' hull; round
        geoms: their inscribed ball at the far side; meshes: always, no cheap bound), and
        the image points (2, N) of the corners of box geoms in front of the camera, and a
        pixel mask (or None) of where meshes may be seen (their image boxes)."""
        geoms = self._candidates
        if geoms.size == 0:
            self._ray_model.geom_group[:] = 0
            return [], np.zeros((2, 0)), None, None
        m, k, cfg = self.model, self.intrinsics, self.config
        aabb = m.geom_aabb[geoms]
        local = aabb[:, None, :3] + aabb[:, None, 3:] * _SIGNS[None]  # (G, 8, 3)
        xmat = data.geom_xmat[geoms].reshape(-1, 3, 3)
        world = np.einsum("gij,gkj->gki", xmat, local) + data.geom_xpos[geoms][:, None, :]
        cam = (world - p) @ R  # camera coordinates (OpenCV)
        z = cam[..., 2]
        a, b = cam[:, _BOX_EDGES[:, 0]], cam[:, _BOX_EDGES[:, 1]]
        za, zb = a[..., 2], b[..., 2]
        crosses = (za - _NEAR_CLIP_M) * (zb - _NEAR_CLIP_M) < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(crosses, (_NEAR_CLIP_M - za) / (zb - za), 0.0)
        clip_pts = a + t[..., None] * (b - a)
        pts = np.concatenate([cam, clip_pts], axis=1)
        valid = np.concatenate([z >= _NEAR_CLIP_M, crosses], axis=1)
        zz = np.where(valid, np.maximum(pts[..., 2], _NEAR_CLIP_M), 1.0)
        u = k.fx * pts[..., 0] / zz + k.cx
        v = k.fy * pts[..., 1] / zz + k.cy
        inf = np.inf
        u_lo, u_hi = np.where(valid, u, inf).min(1), np.where(valid, u, -inf).max(1)
        v_lo, v_hi = np.where(valid, v, inf).min(1), np.where(valid, v, -inf).max(1)
        on_image = (
            valid.any(1) & (u_hi >= 0) & (u_lo <= cfg.width) & (v_hi >= 0) & (v_lo <= cfg.height)
        )
        # Smallest image width (px), a lower bound per geom kind.
        proj = np.stack([u, v], axis=-1) @ _WIDTH_DIRS  # (G, P, 16)
        w_box = (
            np.where(valid[..., None], proj, -inf).max(1)
            - np.where(valid[..., None], proj, inf).min(1)
        ).min(1)
        z_far = np.where(valid, zz, 0.0).max(1)
        w_round = 2.0 * self._cand_inradius * min(k.fx, k.fy) / np.maximum(z_far, _NEAR_CLIP_M)
        width = np.where(self._cand_box, w_box, w_round)
        thin = on_image & (width < 2.0 * cfg.coarse_stride + 1.0)
        out, slow, meshes = [], [], []
        for i in np.flatnonzero(thin | (on_image & (self._cand_slow | self._cand_mesh))):
            u0 = int(max(np.floor(u_lo[i]) - 1, 0))
            u1 = int(min(np.ceil(u_hi[i]) + 2, cfg.width))
            v0 = int(max(np.floor(v_lo[i]) - 1, 0))
            v1 = int(min(np.ceil(v_hi[i]) + 2, cfg.height))
            if u0 < u1 and v0 < v1:
                if thin[i]:
                    out.append((u0, u1, v0, v1))
                if self._cand_slow[i]:
                    slow.append((u0, u1, v0, v1))
                if self._cand_mesh[i]:
                    meshes.append((int(geoms[i]), (u0, u1, v0, v1)))
        # Only geoms in the view frustum stay in the ray model's group 0 this frame: geoms
        # beside or behind the camera would otherwise be tested by every ray (the wrist's
        # links subtend large angles from the camera, defeating MuJoCo's angular culling).
        groups = np.ones(self._ray_model.ngeom, dtype=np.int32)
        groups[self._ray_planes] = 0
        near = (z > 0).any(1) & ~valid.any(1)  # within the clip distance: keep, conservatively
        vis = self._ray_index[geoms[on_image | near]]
        groups[vis[vis >= 0]] = 0
        # Meshes go to group 2, which only rays inside their image boxes see: MuJoCo's angular
        # culling fails for objects near the viewing direction's pole (top views), and every
        # ray would test every triangle.
        mesh_vis = self._ray_index[geoms[(on_image | near) & self._cand_mesh]]
        groups[mesh_vis[mesh_vis >= 0]] = 2
        self._ray_model.geom_group[:] = groups
        slow_mask = self._pixel_mask(slow)
        mesh_mask = self._silhouette_mask(data, p, R, meshes)
        if (near & self._cand_mesh).any():  # a mesh right at the lens: every ray may hit it
            mesh_mask = np.ones(cfg.width * cfg.height, dtype=bool)
        box_corner = valid[:, :8] & self._cand_box[:, None]
        uc, vc = u[:, :8][box_corner], v[:, :8][box_corner]
        inside = (uc >= 0) & (uc < cfg.width) & (vc >= 0) & (vc < cfg.height)
        return out, np.stack([uc[inside], vc[inside]]), slow_mask, mesh_mask

    def _silhouette_mask(self, data, p, R, meshes):
        """Flat pixel mask of where the given meshes [(geom, image box)] may be seen: the
        convex hull of their projected vertices (1.5 px margin) within the box, or the box
        when a vertex is behind the near clip distance. None if no mesh is in view."""
        if not meshes:
            return None
        from scipy.spatial import ConvexHull, QhullError

        cfg, k = self.config, self.intrinsics
        mask = np.zeros((cfg.height, cfg.width), dtype=bool)
        for gi, (u0, u1, v0, v1) in meshes:
            verts = self._mesh_verts.get(gi)
            if verts is None:
                mid = int(self.model.geom_dataid[gi])
                va, vn = self.model.mesh_vertadr[mid], self.model.mesh_vertnum[mid]
                verts = self._mesh_verts[gi] = self.model.mesh_vert[va : va + vn].astype(np.float64)
            Rg = data.geom_xmat[gi].reshape(3, 3)
            cam = (data.geom_xpos[gi] + verts @ Rg.T - p) @ R
            if cam[:, 2].min() < _NEAR_CLIP_M:
                mask[v0:v1, u0:u1] = True
                continue
            uv = np.column_stack(
                [k.fx * cam[:, 0] / cam[:, 2] + k.cx, k.fy * cam[:, 1] / cam[:, 2] + k.cy]
            )
            try:
                eq = ConvexHull(uv).equations  # a u + b v + c <= 0 inside, (a, b) unit
            except QhullError:  # degenerate projection (seen edge-on): use the box
                mask[v0:v1, u0:u1] = True
                continue
            uu, vv = np.meshgrid(np.arange(u0, u1), np.arange(v0, v1))
            inside = (uu[..., None] * eq[:, 0] + vv[..., None] * eq[:, 1] + eq[:, 2] <= 1.5).all(-1)
            mask[v0:v1, u0:u1] |= inside
        return mask.ravel()

    def _pixel_mask(self, rects):
        """Flat pixel mask of the union of [u0, u1) x [v0, v1) boxes, or None if none."""
        if not rects:
            return None
        cfg = self.config
        mask = np.zeros((cfg.height, cfg.width), dtype=bool)
        for u0, u1, v0, v1 in rects:
            mask[v0:v1, u0:u1] = True
        return mask.ravel()
