"""Structured-light (PrimeSense / Asus Xtion) depth noise, applied to an ideal z-depth image.

The model, with its sources (numbers in ``reference/hardware.md``):

- axial noise (Nguyen, Izadi & Lovell 2012, "Modeling Kinect sensor noise for improved 3D
  reconstruction and tracking"): ``sigma_z = 0.0012 + 0.0019 (z - 0.4)^2
  + 0.0001 / sqrt(z) * theta^2 / (pi/2 - theta)^2`` metres, theta the angle between the
  viewing ray and the surface normal;
- lateral noise (same paper): ``sigma_L = 0.8 + 0.035 theta / (pi/2 - theta)`` pixels at the
  native 640 x 480, scaled to the output width; it moves depth edges, so it is applied only
  in a band around depth discontinuities (on smooth surfaces it is already part of sigma_z);
- disparity quantization: the sensor measures disparity ``d = f b / z`` in steps of 1/8 px
  at the native resolution, so depth comes in steps ``dz = z^2 dd / (f b)``;
- missing data (0): beyond the range limits, at grazing incidence (a ramp of dropout
  probability between two angles) and in the projector's shadow beside depth edges (parts of
  the scene the camera sees but the projector, ``baseline`` to its side, does not light).

Everything is vectorized; the random draws come from the ``np.random.Generator`` passed in,
so one seed gives one image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shapegrasp_env.sim import sensor_jit
from shapegrasp_env.sim.workspace import Workspace


@dataclass(frozen=True)
class NoiseParams:
    """Coefficients of the Xtion noise model (defaults: Nguyen et al. 2012, hardware.md)."""

    sigma_base_m: float = 0.0012  # Nguyen 2012, Eq. for sigma_z: constant term
    sigma_quad_m: float = 0.0019  # ... quadratic-in-distance coefficient
    sigma_quad_z0_m: float = 0.4  # ... distance of the minimum
    sigma_angle_m: float = 0.0001  # ... incidence-angle coefficient
    lateral_sigma_px: float = 0.8  # Nguyen 2012 sigma_L at 640x480
    lateral_angle_px: float = 0.035  # ... incidence-angle coefficient of sigma_L
    disparity_step_px: float = 0.125  # PrimeSense sub-pixel disparity step (1/8 px)
    native_width: int = 640  # disparity is measured at the native 640 x 480
    grazing_start_deg: float = 70.0  # dropout probability 0 below this incidence angle
    grazing_full_deg: float = 85.0  # ... and 1 above this one (structured light: no return)
    edge_threshold_m: float = 0.02  # depth jump that counts as an edge for lateral noise
    shadow: bool = True  # projector shadow beside depth edges
    projector_side: int = 1  # +1: projector at +x (right) of the IR camera, -1: left

    def __post_init__(self) -> None:
        if not 0.0 <= self.grazing_start_deg < self.grazing_full_deg <= 90.0:
            raise ValueError(
                "need 0 <= grazing_start_deg < grazing_full_deg <= 90, got "
                f"{self.grazing_start_deg}, {self.grazing_full_deg}"
            )
        if self.projector_side not in (1, -1):
            raise ValueError(f"projector_side must be +1 or -1, got {self.projector_side}")
        if self.disparity_step_px < 0 or self.native_width <= 0:
            raise ValueError("disparity_step_px must be >= 0 and native_width > 0")


def axial_sigma(p: NoiseParams, z: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Standard deviation of the depth noise (m) at depth ``z`` (m), incidence ``theta`` (rad)."""
    theta = np.minimum(theta, np.float32(math.pi / 2 - 1e-3))
    dz = z - np.float32(p.sigma_quad_z0_m)
    rest = np.float32(math.pi / 2) - theta
    ang = (theta * theta) / (rest * rest * np.sqrt(z))
    return (
        np.float32(p.sigma_base_m)
        + np.float32(p.sigma_quad_m) * dz * dz
        + np.float32(p.sigma_angle_m) * ang
    )


def quantization_step(
    p: NoiseParams, z: np.ndarray, fx: float, width: int, baseline_m: float
) -> np.ndarray:
    """Depth step (m) of one disparity step at depth ``z``: ``z^2 dd / (f_native b)``."""
    f_native = fx * p.native_width / width
    return np.asarray(z) ** 2 * p.disparity_step_px / (f_native * baseline_m)


def expected_std(
    p: NoiseParams, z: np.ndarray, theta: np.ndarray, fx: float, width: int, baseline_m: float
) -> np.ndarray:
    """Std of the sensor's depth readings: axial noise and uniform quantization error combined."""
    q = quantization_step(p, z, fx, width, baseline_m)
    return np.sqrt(axial_sigma(p, z, theta) ** 2 + q**2 / 12.0)


def quantize(p: NoiseParams, z: np.ndarray, fx: float, width: int, baseline_m: float) -> np.ndarray:
    """Round depth to the nearest disparity level (what the sensor's triangulation reports)."""
    if p.disparity_step_px == 0:
        return z
    fb = fx * p.native_width / width * baseline_m
    steps = np.maximum(np.rint(np.float32(fb / p.disparity_step_px) / z), 1.0)  # >= 1 level
    return np.float32(fb / p.disparity_step_px) / steps


def grazing_dropout_probability(p: NoiseParams, theta: np.ndarray) -> np.ndarray:
    """Probability that a pixel seen at incidence ``theta`` (rad) returns nothing."""
    t0, t1 = math.radians(p.grazing_start_deg), math.radians(p.grazing_full_deg)
    return np.clip((theta - t0) / (t1 - t0), 0.0, 1.0)


def projector_shadow(
    z: np.ndarray, fx: float, baseline_m: float, side: int, work: Workspace | None = None
) -> np.ndarray:
    """Mask (H, W) of pixels the projector cannot light; ``z`` is z-depth, 0 = nothing there.

    With the projector ``baseline_m`` along +x (``side=+1``), a scene point at column ``u`` is
    at projector column ``p(u) = u - f b / z``. The point is occluded from the projector iff
    some pixel ``u' > u`` in the same row (the epipolar line) has ``p(u') <= p(u)``.

    Such a ``u'`` is at most ``D`` = (largest - smallest disparity in the image) to the right
    (``u' - u <= d(u') - d(u)``), so the minimum of ``p`` over the next ``D`` pixels decides.
    It is built by doubling windows over the rows laid end to end, each padded with ``D``
    (rounded up to a power of 2) missing pixels, in ``log2 D`` contiguous passes; only rows
    where ``p`` fails to increase somewhere (at a finite right-hand value) can hold a
    shadowed pixel, and only they are scanned. ``work``: reuse its arrays (the result is one).
    """
    work = work or Workspace()
    if sensor_jit.ENABLED and z.dtype == np.float32:  # the scan that cuts them, on a copy
        cut = work.get("shadow_cut", z.shape)
        np.copyto(cut, z)
        sensor_jit.cut_shadow(cut, np.float32(fx * baseline_m), side < 0)
        shadow = np.greater(z, 0, out=work.get("shadow", z.shape, bool))
        shadow &= cut == 0
        return shadow
    if side < 0:  # mirror the problem so the projector is always to the right
        z = z[:, ::-1]
    height, width = z.shape
    n = height * width
    seen = np.greater(z, 0, out=work.get("seen", z.shape, bool))
    unseen = np.logical_not(seen, out=work.get("unseen", z.shape, bool))
    shadow = work.get("shadow", z.shape, bool)
    shadow[:] = False
    fb = np.float32(fx * baseline_m)
    proj = work.get("proj", z.shape)
    with np.errstate(divide="ignore"):
        np.divide(fb, z, out=proj)  # disparity, inf where z == 0
    np.subtract(np.arange(width, dtype=np.float32), proj, out=proj)
    np.copyto(proj, np.float32(np.inf), where=unseen)  # nothing there: occludes nothing
    flat = proj.reshape(n)  # rows end to end: contiguous passes
    drop, finite = work.get("drop", n, bool), work.get("finite", n, bool)
    np.greater_equal(flat[:-1], flat[1:], out=drop[:-1])
    drop[:-1] &= np.less(flat[1:], np.inf, out=finite[:-1])
    drop[width - 1 :: width] = False  # a row's last pixel against the next row's first
    rows = np.flatnonzero(drop.reshape(height, width).any(axis=1))
    if rows.size:
        nearest = work.get("nearest", z.shape)
        np.copyto(nearest, z)
        np.copyto(nearest, np.float32(np.inf), where=unseen)
        reach = math.ceil(float(fb) / float(nearest.min()) - float(fb) / float(z.max())) + 2
        pad = 1 << max(min(reach, width) - 1, 0).bit_length()  # power of 2 >= reach
        row_proj = np.take(proj, rows, axis=0, out=work.get("row_proj", z.shape)[: rows.size])
        size = rows.size * (width + pad)  # <= 3 n: pad < 2 width
        a, b = work.get("window_a", 3 * n)[:size], work.get("window_b", 3 * n)[:size]
        window = a.reshape(rows.size, width + pad)
        window[:, :width] = row_proj
        window[:, width:] = np.inf
        b[-pad:] = np.inf
        s = 1
        while s < pad:  # a[u] = min(p[u : u + s]), then s doubles; tails stay padding
            np.minimum(a[:-s], a[s:], out=b[:-s])
            a, b, s = b, a, 2 * s
        ahead = a.reshape(rows.size, width + pad)[:, 1:width]  # min(p[u + 1 : u + 1 + pad])
        shadow[rows, :-1] = (row_proj[:, :-1] >= ahead) & seen[rows, :-1]
    return shadow[:, ::-1] if side < 0 else shadow


def edge_band(z: np.ndarray, threshold: float, work: Workspace | None = None) -> np.ndarray:
    """Pixels next to a depth discontinuity (jump > ``threshold`` or valid/missing border).
    ``work``: reuse its arrays (the result is one)."""
    work = work or Workspace()
    band = work.get("band", z.shape, bool)
    if sensor_jit.ENABLED and z.dtype == np.float32:
        sensor_jit.edge_band(np.ascontiguousarray(z), np.float32(threshold), band)
        return band
    band[:] = False
    jump = work.get("jump", z.shape)
    big = work.get("big", z.shape, bool)
    for later, earlier in (
        ((slice(None), slice(1, None)), (slice(None), slice(None, -1))),  # along rows
        ((slice(1, None), slice(None)), (slice(None, -1), slice(None))),  # along columns
    ):
        d = np.subtract(z[later], z[earlier], out=jump[earlier])
        np.abs(d, out=d)
        m = np.greater(d, threshold, out=big[earlier])
        band[later] |= m
        band[earlier] |= m
    return band


def standard_normals(rng: np.random.Generator, n: int, work: Workspace | None = None) -> np.ndarray:
    """``n`` float32 draws of N(0, 1) (the axial noise's); ``work``: the array to reuse."""
    out = work.get("normals", n) if work is not None else None
    return rng.standard_normal(n, dtype=np.float32, out=out)


class DepthNoise:
    """The noise model for one camera and image size, with its work arrays kept.

    Gives the values of the functions above (same float32 operations in the same order).
    ``apply`` draws, in this order: the lateral offsets (2 normals per edge-band pixel), one
    normal per pixel for the axial noise (``standard_normals``), one uniform per pixel at risk
    of a grazing dropout.
    """

    def __init__(
        self,
        p: NoiseParams,
        width: int,
        height: int,
        fx: float,
        baseline_m: float,
        min_range: float,
        max_range: float,
    ) -> None:
        self.params, self.width, self.height = p, width, height
        self.fx, self.baseline_m = fx, baseline_m
        self.min_range, self.max_range = min_range, max_range
        self._lateral_scale = width / p.native_width
        self._grazing_start = np.float32(math.radians(p.grazing_start_deg))
        self._levels = None  # disparity levels times depth: z = levels / steps
        if p.disparity_step_px > 0:
            fb = fx * p.native_width / width * baseline_m
            self._levels = np.float32(fb / p.disparity_step_px)
        self._work = Workspace()
        t0, t1 = math.radians(p.grazing_start_deg), math.radians(p.grazing_full_deg)
        self._consts = np.array(
            [p.sigma_base_m, p.sigma_quad_m, p.sigma_quad_z0_m, p.sigma_angle_m, min_range,
             max_range, t0, t1 - t0], dtype=np.float32,
        )  # fmt: skip
        self._lateral_consts = np.array(
            [p.lateral_sigma_px, p.lateral_angle_px, self._lateral_scale], dtype=np.float32
        )

    def apply(
        self,
        z: np.ndarray,
        cos_incidence: np.ndarray,
        rng: np.random.Generator,
        overwrite: bool = False,
    ) -> np.ndarray:
        """Noisy float32 depth (a new array) from ideal z-depth ``z`` (H, W; 0 = no hit) and
        |cos(incidence)|. ``overwrite``: work in the two inputs (C-contiguous float32), which
        are then garbage, instead of in copies."""
        p, height, width, work = self.params, self.height, self.width, self._work
        if z.shape != (height, width) or cos_incidence.shape != (height, width):
            raise ValueError(f"images are {z.shape}, this noise model is for {(height, width)}")
        n = height * width
        if overwrite and all(
            a.dtype == np.float32 and a.flags.c_contiguous for a in (z, cos_incidence)
        ):
            zf, cf = z.reshape(n), cos_incidence.reshape(n)
        else:
            zf, cf = work.get("z", n), work.get("cos", n)
            np.copyto(zf, z.reshape(n), casting="same_kind")
            np.copyto(cf, cos_incidence.reshape(n), casting="same_kind")
        if sensor_jit.ENABLED and sensor_jit.draws_match_numpy():
            return self._apply_compiled(zf, cf, rng).reshape(height, width)
        z2 = zf.reshape(height, width)
        if p.shadow:
            shadow = projector_shadow(z2, self.fx, self.baseline_m, p.projector_side, work)
            np.copyto(z2, np.float32(0.0), where=shadow)

        # Lateral noise: edge pixels take the depth of a neighbour drawn from N(0, sigma_L).
        band = np.flatnonzero(edge_band(z2, p.edge_threshold_m, work))
        if band.size:
            th = np.arccos(np.clip(cf[band], 0.0, 1.0))
            th_ratio = th / (np.float32(math.pi / 2) - np.minimum(th, np.float32(1.5)))
            sigma_l = (p.lateral_sigma_px + p.lateral_angle_px * th_ratio) * self._lateral_scale
            offs = rng.standard_normal((2, band.size), dtype=np.float32) * sigma_l
            offs = np.rint(offs).astype(np.intp)
            vv = np.clip(band // width + offs[0], 0, height - 1)
            uu = np.clip(band % width + offs[1], 0, width - 1)
            src = vv * width + uu
            z_new, c_new = zf[src], cf[src]
            zf[band], cf[band] = z_new, c_new

        # Axial noise and quantization, dense over the image (cheaper than gathering the valid).
        theta = np.arccos(np.minimum(cf, np.float32(1.0), out=cf), out=cf)
        valid = np.greater(zf, 0, out=work.get("valid", n, bool))
        zq, keep, at_risk = self._axial_quantize(zf, theta, valid, rng)
        keep[self._grazing_dropouts(theta, at_risk, rng)] = False
        np.copyto(zq, np.float32(0.0), where=np.logical_not(keep, out=keep))
        return zq.reshape(height, width)

    def _apply_compiled(self, zf: np.ndarray, cf: np.ndarray, rng: np.random.Generator):
        """``apply`` on the flat work images by the numba kernels, which take the Generator
        and draw from it what the numpy code draws, in the same order and with numpy's
        float32 algorithms (``sensor_jit.standard_normals``); the arccos stays numpy (its
        SIMD code need not match libm's acosf to the last bit). Returns the flat depth."""
        p, height, width, work = self.params, self.height, self.width, self._work
        n = height * width
        z2 = zf.reshape(height, width)
        if p.shadow:
            sensor_jit.cut_shadow(z2, np.float32(self.fx * self.baseline_m), p.projector_side < 0)
        band = work.get("band_pixels", n, np.intp)
        band = band[: sensor_jit.edge_pixels(z2, np.float32(p.edge_threshold_m), cf, band)]
        if band.size:
            th = np.arccos(np.clip(cf[band], 0.0, 1.0))
            scratch = work.get("lateral", (3, 2 * n))
            sensor_jit.lateral_shift(
                band, th, rng, self._lateral_consts, width, height, zf, cf, scratch
            )
        theta = np.arccos(cf, out=cf)  # (capped at 1 by edge_pixels)
        zq = np.empty(n, np.float32)
        sensor_jit.axial_noise(zf, theta, rng, self._consts, np.float32(self._levels or 0.0), zq)
        return zq

    def _grazing_dropouts(
        self, theta: np.ndarray, at_risk: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        """Flat indices of the pixels that drop out at grazing incidence: one uniform draw
        per pixel ``at_risk`` (where the dropout probability is not zero)."""
        risky = np.flatnonzero(at_risk)
        if not risky.size:
            return risky
        prob = grazing_dropout_probability(self.params, theta[risky])
        return risky[rng.random(risky.size, dtype=np.float32) < prob]

    def _axial_quantize(self, zf, theta, valid, rng):
        """numpy version of ``sensor_jit.axial_quantize``: readings, kept, at risk."""
        n, work = zf.size, self._work
        zs = work.get("zs", n)
        zs.fill(1.0)
        np.copyto(zs, zf, where=valid)
        zn = self._axial_sigma(zs, theta)
        zn *= standard_normals(rng, n, work)
        zn += zs
        np.maximum(zn, np.float32(1e-3), out=zn)
        if self._levels is not None:  # quantize(): levels / max(rint(levels / z), 1)
            steps = np.divide(self._levels, zn, out=work.get("steps", n))
            np.rint(steps, out=steps)
            np.maximum(steps, np.float32(1.0), out=steps)
            zq = np.divide(self._levels, steps)
        else:
            zq = zn.copy()
        keep = np.greater_equal(zq, self.min_range, out=work.get("keep", n, bool))
        keep &= valid
        keep &= np.less_equal(zq, self.max_range, out=valid)
        at_risk = np.greater(theta, self._grazing_start, out=work.get("risk", n, bool))
        return zq, keep, np.logical_and(keep, at_risk, out=at_risk)

    def _axial_sigma(self, z: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """``axial_sigma(p, z, theta)`` in a work array (same operations, same order)."""
        p, n, work = self.params, z.size, self._work
        ang = np.minimum(theta, np.float32(math.pi / 2 - 1e-3), out=work.get("ang", n))
        rest = np.subtract(np.float32(math.pi / 2), ang, out=work.get("rest", n))
        rest *= rest
        ang *= ang
        rest *= np.sqrt(z, out=work.get("sigma", n))
        ang /= rest  # theta^2 / (rest^2 sqrt(z))
        ang *= np.float32(p.sigma_angle_m)
        dz = np.subtract(z, np.float32(p.sigma_quad_z0_m), out=rest)
        sigma = np.multiply(dz, np.float32(p.sigma_quad_m), out=work.get("sigma", n))
        sigma *= dz
        sigma += np.float32(p.sigma_base_m)
        sigma += ang
        return sigma


def apply_noise(
    p: NoiseParams,
    z: np.ndarray,
    cos_incidence: np.ndarray,
    rng: np.random.Generator,
    fx: float,
    baseline_m: float,
    min_range: float,
    max_range: float,
) -> np.ndarray:
    """Noisy float32 depth from ideal z-depth ``z`` (H, W; 0 = no hit) and |cos(incidence)|."""
    height, width = z.shape
    model = DepthNoise(p, width, height, fx, baseline_m, min_range, max_range)
    return model.apply(z, cos_incidence, rng)
