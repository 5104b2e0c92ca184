"""Synthetic depth images with known truth: analytic ray casting plus Kinect-like noise.

Used by the tests and the benchmark to exercise the pipeline before (and apart from) the
simulator. Shapes are given in the world frame; the camera in the OpenCV convention.
Noise model (Nguyen, Izadi & Lovell 2012, see ``reference/hardware.md``): axial
``sigma = 0.0012 + 0.0019 (z - 0.4)^2 + 0.0001/sqrt(z) * theta^2 / (pi/2 - theta)^2`` m,
disparity quantization of 1/8 px with a 75 mm baseline, no return at grazing angles,
below the minimum range, and beyond the maximum range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shapegrasp_env.perception.camera import CameraIntrinsics


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, 0.0, 1.0)) -> np.ndarray:
    """``world_T_camera`` (OpenCV: z forward, y down) of a camera at ``eye`` facing ``target``."""
    eye = np.asarray(eye, float)
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, np.array([0.0, 1.0, 0.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def _no_hit(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.full(n, np.inf), np.zeros((n, 3))


@dataclass(frozen=True)
class Plane:
    """Infinite plane through ``point`` with unit ``normal``."""

    point: tuple[float, float, float]
    normal: tuple[float, float, float]

    def intersect(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = np.asarray(self.normal, float) / np.linalg.norm(self.normal)
        denom = d @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((np.asarray(self.point) - o) @ n) / denom
        t = np.where((np.abs(denom) > 1e-12) & (t > 0), t, np.inf)
        return t, np.broadcast_to(n, d.shape).copy()


@dataclass(frozen=True)
class Sphere:
    """Ball of ``radius`` at ``center``."""

    center: tuple[float, float, float]
    radius: float

    def intersect(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = np.asarray(self.center, float)
        oc = o - c
        a = np.einsum("ij,ij->i", d, d)
        b = 2 * (d @ oc)
        cc = oc @ oc - self.radius**2
        disc = b * b - 4 * a * cc
        ok = disc >= 0
        sq = np.sqrt(np.where(ok, disc, 0.0))
        t = np.where(ok, (-b - sq) / (2 * a), np.inf)
        t = np.where(t > 0, t, np.inf)
        p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
        return t, (p - c) / self.radius


@dataclass(frozen=True)
class Cylinder:
    """Solid capped cylinder: ``center`` at mid-height, unit ``axis``."""

    center: tuple[float, float, float]
    axis: tuple[float, float, float]
    radius: float
    height: float

    def intersect(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = np.asarray(self.center, float)
        u = np.asarray(self.axis, float) / np.linalg.norm(self.axis)
        oc = o - c
        d_par = d @ u
        o_par = oc @ u
        d_perp = d - d_par[:, None] * u
        o_perp = oc - o_par * u
        a = np.einsum("ij,ij->i", d_perp, d_perp)
        b = 2 * (d_perp @ o_perp)
        cc = o_perp @ o_perp - self.radius**2
        disc = b * b - 4 * a * cc
        ok = (disc >= 0) & (a > 1e-12)
        sq = np.sqrt(np.where(ok, disc, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            t_side = np.where(ok, (-b - sq) / (2 * a), np.inf)
        h = o_par + t_side * d_par
        t_side = np.where((t_side > 0) & (np.abs(h) <= self.height / 2), t_side, np.inf)
        p_side = o + np.where(np.isfinite(t_side), t_side, 0)[:, None] * d
        n_side = p_side - c - ((p_side - c) @ u)[:, None] * u
        n_side /= np.maximum(np.linalg.norm(n_side, axis=1, keepdims=True), 1e-12)
        t_best, n_best = t_side, n_side
        for sign in (1.0, -1.0):
            cap = c + sign * u * self.height / 2
            with np.errstate(divide="ignore", invalid="ignore"):
                t_cap = ((cap - o) @ u) / d_par
            p = o + np.where(np.isfinite(t_cap), t_cap, 0)[:, None] * d
            r2 = np.einsum("ij,ij->i", p - cap, p - cap)
            t_cap = np.where((t_cap > 0) & (r2 <= self.radius**2), t_cap, np.inf)
            better = t_cap < t_best
            t_best = np.where(better, t_cap, t_best)
            n_best = np.where(better[:, None], sign * u, n_best)
        return t_best, n_best


@dataclass(frozen=True)
class Box:
    """Oriented box: ``center``, columns of ``rotation`` are its axes, full ``size``."""

    center: tuple[float, float, float]
    rotation: tuple[tuple[float, float, float], ...]
    size: tuple[float, float, float]

    def intersect(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        R = np.asarray(self.rotation, float)
        half = np.asarray(self.size, float) / 2
        ol = (o - np.asarray(self.center)) @ R
        dl = d @ R
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-half - ol) / dl
            t2 = (half - ol) / dl
        tmin = np.fmin(t1, t2)
        tmax = np.fmax(t1, t2)
        t_near = np.max(tmin, axis=1)
        t_far = np.min(tmax, axis=1)
        hit = (t_near <= t_far) & (t_near > 0)
        face = np.argmax(tmin, axis=1)
        sign = -np.sign(dl[np.arange(len(d)), face])
        n_local = np.zeros_like(d)
        n_local[np.arange(len(d)), face] = sign
        return np.where(hit, t_near, np.inf), n_local @ R.T


def disk(center, normal, radius: float, thickness: float) -> Cylinder:
    """A flat disk is a short cylinder."""
    return Cylinder(center=center, axis=normal, radius=radius, height=thickness)


@dataclass(frozen=True)
class SensorNoise:
    """Kinect-class depth noise; ``enabled=False`` gives exact z-depth."""

    enabled: bool = True
    baseline: float = 0.075  # m, projector-camera
    disparity_step_px: float = 0.125
    max_incidence_deg: float = 80.0  # no return at more grazing angles
    min_range: float = 0.45
    max_range: float = 3.5


def render_depth(
    shapes: list,
    intrinsics: CameraIntrinsics,
    world_T_camera: np.ndarray,
    rng: np.random.Generator | None = None,
    noise: SensorNoise | None = None,
) -> np.ndarray:
    """(H, W) float32 z-depth in metres (0 = no reading) of ``shapes`` seen by the camera."""
    noise = noise or SensorNoise()
    rays_c = intrinsics.pixel_rays().reshape(-1, 3)
    R = world_T_camera[:3, :3]
    o = world_T_camera[:3, 3]
    d = rays_c @ R.T  # camera z-component of d is 1: the ray parameter t is the z-depth
    t = np.full(len(d), np.inf)
    normal = np.zeros_like(d)
    for shape in shapes:
        ts, ns = shape.intersect(o, d)
        closer = ts < t
        t = np.where(closer, ts, t)
        normal = np.where(closer[:, None], ns, normal)
    z = t.copy()
    if noise.enabled:
        if rng is None:
            raise ValueError("render_depth with noise needs an np.random.Generator")
        dn = d / np.linalg.norm(d, axis=1, keepdims=True)
        cos_inc = np.abs(np.einsum("ij,ij->i", dn, normal))
        theta = np.arccos(np.clip(cos_inc, 0.0, 1.0))
        finite = np.isfinite(z)
        zf = np.where(finite, z, 1.0)
        theta_c = np.minimum(theta, np.radians(89.0))
        sigma = 0.0012 + 0.0019 * (zf - 0.4) ** 2 + (
            0.0001 / np.sqrt(zf) * theta_c**2 / (np.pi / 2 - theta_c) ** 2
        )
        zf = zf + rng.standard_normal(len(zf)) * sigma
        fb = intrinsics.fx * noise.baseline
        step = noise.disparity_step_px
        disp = np.round(fb / np.maximum(zf, 1e-3) / step) * step
        zf = fb / np.maximum(disp, 1e-9)
        bad = (~finite) | (theta > np.radians(noise.max_incidence_deg))
        bad |= (zf < noise.min_range) | (zf > noise.max_range)
        z = np.where(bad, 0.0, zf)
    else:
        z = np.where(np.isfinite(z), z, 0.0)
    return z.reshape(intrinsics.height, intrinsics.width).astype(np.float32)


def table_scene(table_height: float = 0.0) -> Plane:
    """The support plane z = ``table_height`` (normal up)."""
    return Plane(point=(0.0, 0.0, table_height), normal=(0.0, 0.0, 1.0))


def camera_on_sphere(target, distance: float, elevation_deg: float,
                     azimuth_deg: float) -> np.ndarray:
    """``world_T_camera`` looking at ``target`` from ``distance`` at the given elevation/azimuth."""
    el, az = np.radians(elevation_deg), np.radians(azimuth_deg)
    target = np.asarray(target, float)
    eye = target + distance * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az),
                                        np.sin(el)])
    return look_at(eye, target)


def several_objects_scene() -> list:
    """A table with a ball, an upright and a lying cylinder, a box and a disk (benchmark)."""
    return [
        table_scene(),
        Sphere(center=(0.0, 0.0, 0.04), radius=0.04),
        Cylinder(center=(0.15, 0.12, 0.08), axis=(0, 0, 1), radius=0.035, height=0.16),
        Cylinder(center=(-0.12, 0.15, 0.03), axis=(1, 0.3, 0), radius=0.03, height=0.18),
        Box(center=(0.15, -0.12, 0.05), rotation=tuple(map(tuple, np.eye(3))),
            size=(0.06, 0.1, 0.1)),
        disk(center=(-0.12, -0.13, 0.008), normal=(0, 0, 1), radius=0.06, thickness=0.016),
    ]
