"""Coarse-to-fine ray casting of a depth image: cast a grid, interpolate planar faces.

Every ``stride``-th pixel (and the last row and column) is cast first. A grid cell whose four
corners hit the same geom with the same normal is one planar face, where inverse depth is
affine in the pixel coordinates, so it is interpolated exactly (bilinearly, in float32); every
other cell is cast in full. Cells are also cast in full where something could hide between
grid samples: inside the image box of every geom that may look thinner than two grid steps,
and around the image of every box corner (a silhouette corner can poke into a cell between its
grid corners). See docs/sensor.md for the argument and its limits.

On a planar face ``n . X = c`` (camera frame, ``X = z r`` with ``r = (x, y, 1)``), ``1/z =
(n . r) / c``, so the incidence cosine ``|n . r| / |r|`` is ``|c| (1/z) / |r|``: one value per
cell carries the cosines of its interpolated pixels too.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from shapegrasp_env.perception.camera import CameraIntrinsics
from shapegrasp_env.sim import sensor_jit
from shapegrasp_env.sim.raycast import FrameView, RayModel

_NORMAL_KEY = np.array([0.5773502691896258, 0.2113248654051871, 0.7886751345948129])
_NEIGHBOURS = np.array([(dv, du) for dv in (-1, 0, 1) for du in (-1, 0, 1)]).T  # 3x3 cells


@dataclass(frozen=True)
class CastImage:
    """One ideal image, flat (H * W): z-depth (float32, 0 = no hit within max range), |cos
    incidence| (float32), and how to get the hit geom ids (``geom_ids()``). The arrays may be
    the grid's work buffers: valid until its next ``cast_image``."""

    depth: np.ndarray
    cos_incidence: np.ndarray
    rays_cast: int
    _base_gid: np.ndarray  # per pixel, or per grid corner when ``_c00`` maps pixels to them
    _c00: np.ndarray | None
    _cast_gid: tuple[tuple[np.ndarray, np.ndarray], ...]  # (pixels, their geom ids)

    def geom_ids(self) -> np.ndarray:
        """Hit geom id per pixel (-1: none); built on demand (the noisy frame needs none)."""
        gid = self._base_gid[self._c00] if self._c00 is not None else self._base_gid.copy()
        for pix, g in self._cast_gid:
            gid[pix] = g
        gid[self.depth <= 0] = -1
        return gid


class CoarseGrid:
    """The pixel grid of one camera and stride, and the casting of one image through it."""

    def __init__(self, intrinsics: CameraIntrinsics, stride: int, max_range: float) -> None:
        W, H, s = intrinsics.width, intrinsics.height, stride
        self.width, self.height, self.stride, self.max_range = W, H, s, max_range
        rays = intrinsics.pixel_rays().reshape(-1, 3)  # z = 1: ray parameter = z-depth
        self._rays = rays
        self._rinv = (1.0 / np.sqrt(np.einsum("ij,ij->i", rays, rays))).astype(np.float32)
        self._cutoff = max_range * float(np.linalg.norm(rays[0]))  # the corner's ray is longest
        self._all = np.arange(W * H)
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
        self._need = np.empty(self._tile_pix.size, dtype=self._tile_pix.dtype)
        self._bj1, self._bi1 = self._bj + 1, self._bi + 1
        self._rows = [np.empty((hc, W), dtype=np.float32) for _ in range(2)]
        self._images = [np.empty(H * W, dtype=np.float32) for _ in range(4)]
        self._mask = np.empty(H * W, dtype=bool)

    def cast_image(
        self,
        caster: RayModel,
        data: mujoco.MjData,
        p: np.ndarray,
        R: np.ndarray,
    ) -> CastImage:
        """Cast the image of the camera at ``p`` with rotation ``R`` (OpenCV to world)."""
        view = caster.view(data, p, R)
        if not self._interp:
            vec = self._rays @ R.T
            d, g, nrm = caster.cast(data, p, vec, self._all, view, self._cutoff)
            depth = d.astype(np.float32)
            depth[(d <= 0) | (d > self.max_range)] = 0.0
            return CastImage(depth, self._cos(nrm, vec, self._rinv), d.size, g, None, ())
        return self._coarse_to_fine(caster, data, p, R, view)

    @staticmethod
    def _cos(nrm: np.ndarray, vec: np.ndarray, rinv: np.ndarray) -> np.ndarray:
        """|cos incidence| of world normals and world rays (``rinv``: 1 / |ray|), float32."""
        dots = np.einsum("ij,ij->i", nrm, vec)
        return np.abs(dots.astype(np.float32)) * rinv

    def _coarse_to_fine(self, caster, data, p, R, view: FrameView) -> CastImage:
        corners, cutoff = self._corner_pix, self._cutoff
        vec_c = self._corner_rays @ R.T
        cd, cg, cn = caster.cast(data, p, vec_c, corners, view, cutoff)
        hc, wc = self._hc, self._wc
        g = cg.reshape(hc, wc)
        key = (cn @ _NORMAL_KEY).reshape(hc, wc)  # equal normals <=> equal keys (generic key)
        uniform = self._uniform(g, key, caster.interpolable)
        self._mark_box_corners(uniform, view.box_corners)
        self._mark_rects(uniform, view.thin_rects)
        need = self._pixels_to_cast(uniform)
        vec_n = np.take(self._rays, need, axis=0) @ R.T  # take: ~6x faster than rays[need]
        nd, ng, nn = caster.cast(data, p, vec_n, need, view, cutoff)

        # Interpolate inverse depth everywhere (separably), then overwrite what was cast.
        f32 = np.float32
        inv, plane = self._corner_planes(cd, cn, vec_c)
        inv = inv.reshape(hc, wc)
        full, tmp, depth, cos = self._images
        far = f32(self.max_range)
        if sensor_jit.ENABLED:
            sensor_jit.interpolate_planes(
                inv, self._bi, self._bj, self._wv0, self._wv1, self._wu0, self._wu1, plane,
                self._c00, self._rinv, far, depth, cos, self._rows[0],
            )  # fmt: skip
        else:
            self._interpolate(inv, plane, full, tmp, depth, cos)
        self._write_cast(corners, cd, cn, vec_c, depth, cos)
        self._write_cast(need, nd, nn, vec_n, depth, cos)
        if not sensor_jit.ENABLED:  # (the kernel leaves no z beyond the max range)
            np.copyto(depth, f32(0.0), where=np.greater(depth, far, out=self._mask))
        gid_sets = ((corners, cg), (need, ng))
        return CastImage(depth, cos, corners.size + need.size, cg, self._c00, gid_sets)

    @staticmethod
    def _uniform(g: np.ndarray, key: np.ndarray, interpolable: np.ndarray) -> np.ndarray:
        """Per grid cell: its four corners hit one geom that may be interpolated, with equal
        normal keys (within 1e-7 of the first corner's), or all four hit nothing."""
        if sensor_jit.ENABLED:
            uniform = np.empty((g.shape[0] - 1, g.shape[1] - 1), dtype=bool)
            sensor_jit.uniform_cells(g, key, interpolable, uniform)
            return uniform
        g00, k00 = g[:-1, :-1], key[:-1, :-1]
        uniform = (g00 == g[:-1, 1:]) & (g00 == g[1:, :-1]) & (g00 == g[1:, 1:])
        uniform &= np.abs(k00 - key[:-1, 1:]) < 1e-7
        uniform &= np.abs(k00 - key[1:, :-1]) < 1e-7
        uniform &= np.abs(k00 - key[1:, 1:]) < 1e-7
        uniform &= np.where(g00 >= 0, interpolable[np.maximum(g00, 0)], True)
        return uniform

    def _mark_box_corners(self, uniform: np.ndarray, uv: np.ndarray) -> None:
        """Blocks around the image ``uv`` (2, N) of a box corner are cast too: a silhouette
        corner can poke into a block between its four grid corners (smooth silhouettes only
        by < s^2/8r px)."""
        if not uv.size:
            return
        if sensor_jit.ENABLED:
            sensor_jit.mark_box_corners(uv, self._bj, self._bi, uniform)
            return
        hc, wc = self._hc, self._wc
        bu = self._bj[np.clip(uv[0].astype(np.intp), 0, self.width - 1)]
        bv = self._bi[np.clip(uv[1].astype(np.intp), 0, self.height - 1)]
        rows = np.clip(bv[:, None] + _NEIGHBOURS[0], 0, hc - 2)
        cols = np.clip(bu[:, None] + _NEIGHBOURS[1], 0, wc - 2)
        uniform[rows, cols] = False

    def _pixels_to_cast(self, uniform: np.ndarray) -> np.ndarray:
        """The pixels of the tiles that are not uniform, tile by tile, grid pixels left out
        (a few repeats in padded border tiles are harmless)."""
        if sensor_jit.ENABLED:
            need = self._need
            return need[: sensor_jit.pixels_to_cast(uniform, self._tile_pix, need)].copy()
        need = self._tile_pix[~uniform.ravel()].ravel()
        return need[need >= 0]

    @staticmethod
    def _corner_planes(cd: np.ndarray, cn: np.ndarray, vec_c: np.ndarray):
        """Per grid corner: float32 inverse depth (0: no hit) and ``|c|``, c = z (n . r), from
        which the cosines of a planar cell follow (``|c| (1/z) / |r|``)."""
        f32 = np.float32
        inv = np.empty(cd.shape, dtype=f32)
        if sensor_jit.ENABLED:  # the dot products in the kernel, summed as the einsum sums
            plane = np.empty(cd.shape, dtype=f32)
            sensor_jit.corner_planes(cd, cn, vec_c, inv, plane)
            return inv, plane
        dots = np.einsum("ij,ij->i", cn, vec_c)
        inv.fill(0.0)
        np.divide(f32(1.0), cd, out=inv, where=cd > 0, casting="unsafe")
        return inv, np.abs((cd * dots).astype(f32))

    def _write_cast(self, pix, dist, normals, vec, depth, cos) -> None:
        """Write cast rays into the image: z (no hit: -1 -> 0; 0 beyond the max range) and
        |cos incidence| of the rays ``vec`` at the surfaces' ``normals``."""
        f32 = np.float32
        far = f32(self.max_range)
        if sensor_jit.ENABLED:
            # the dot products in the kernel, summed as _cos's einsum sums (sensor_jit._dot3)
            sensor_jit.write_cast(pix, dist, normals, vec, self._rinv, far, depth, cos)
            return
        z = np.maximum(dist.astype(f32), f32(0.0))
        z[z > far] = 0.0
        depth[pix] = z
        cos[pix] = self._cos(normals, vec, self._rinv[pix])

    def _interpolate(self, inv, plane, full, tmp, depth, cos) -> None:
        """numpy version of ``sensor_jit.interpolate_planes`` (same operations, same order)."""
        f32 = np.float32
        rows, rows_tmp = self._rows
        np.multiply(np.take(inv, self._bj, axis=1, out=rows), self._wu0, out=rows)
        rows += np.multiply(np.take(inv, self._bj1, axis=1, out=rows_tmp), self._wu1, out=rows_tmp)
        full2, tmp2 = full.reshape(self.height, self.width), tmp.reshape(self.height, self.width)
        np.multiply(np.take(rows, self._bi, axis=0, out=full2), self._wv0[:, None], out=full2)
        full2 += np.multiply(
            np.take(rows, self._bi1, axis=0, out=tmp2), self._wv1[:, None], out=tmp2
        )
        hit = np.greater(full, 0, out=self._mask)
        depth.fill(0.0)
        np.divide(f32(1.0), full, out=depth, where=hit)
        np.take(plane, self._c00, out=cos)
        cos *= full
        cos *= self._rinv

    def _mark_rects(self, uniform: np.ndarray, rects) -> None:
        """Tiles touching the given [u0, u1) x [v0, v1) pixel boxes are not uniform."""
        W, H = self.width, self.height
        for u0, u1, v0, v1 in rects:
            i0, i1 = self._bi[max(v0 - 1, 0)], self._bi[min(v1, H - 1)]
            j0, j1 = self._bj[max(u0 - 1, 0)], self._bj[min(u1, W - 1)]
            uniform[i0 : i1 + 1, j0 : j1 + 1] = False
