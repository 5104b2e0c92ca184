"""Pinhole camera model in the OpenCV convention (x right, y down, z forward).

Perception trusts nothing it is given: ``CameraIntrinsics`` checks itself when built, and
``as_pose`` checks a ``world_T_camera``; both raise ValueError saying what is wrong.
``depth_to_world_points`` turns a z-depth image into a world-frame point cloud.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Integral, Real
from typing import Any

import numpy as np

MAX_FOV_DEG = 170.0
"""Widest field of view (each axis) of a pinhole model: a focal length shorter than
``(size / 2) / tan(85 deg)`` pixels is not one (it puts the scene many metres sideways)."""
MIN_FOV_DEG = 0.5
"""Narrowest field of view (each axis): a longer focal length is not a depth camera's."""
ROTATION_TOL = 1e-4
"""Largest deviation of ``R^T R`` from the identity (float32/float64 input); float16 input gets
``4 * eps(float16)``."""
EXACT_ROTATION_TOL = 1e-9
"""Poses deviating more than this (but within ``ROTATION_TOL``) are made exactly rigid."""


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of an organized depth image of ``height`` x ``width`` pixels.

    ``fx``, ``fy`` (pixels) must be finite and positive, with a field of view within
    [``MIN_FOV_DEG``, ``MAX_FOV_DEG``]; the principal point ``cx``, ``cy`` must lie on the image
    (``0 <= cx <= width``, ``0 <= cy <= height``); ``width``, ``height`` positive integers.
    Numpy scalars are converted to Python numbers; anything else is a ValueError.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, Integral):
                raise ValueError(f"CameraIntrinsics.{name} must be a positive integer, "
                                 f"got {value!r}")
            if value < 1:
                raise ValueError(f"CameraIntrinsics.{name} must be >= 1, got {value}")
            object.__setattr__(self, name, int(value))
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, Real):
                raise ValueError(f"CameraIntrinsics.{name} must be a number (pixels), "
                                 f"got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"CameraIntrinsics.{name} must be finite, got {value!r}")
            object.__setattr__(self, name, float(value))
        for f, size, axis in ((self.fx, self.width, "x"), (self.fy, self.height, "y")):
            if not f > 0:
                raise ValueError(f"CameraIntrinsics.f{axis} must be > 0 pixels, got {f!r}")
            fov = math.degrees(2.0 * math.atan(size / 2.0 / f))
            if not MIN_FOV_DEG <= fov <= MAX_FOV_DEG:
                raise ValueError(
                    f"CameraIntrinsics.f{axis} = {f!r} px gives a {fov:.3g} deg field of view "
                    f"over {size} px; a pinhole depth camera has {MIN_FOV_DEG:g}-{MAX_FOV_DEG:g}"
                )
        if not (0.0 <= self.cx <= self.width and 0.0 <= self.cy <= self.height):
            raise ValueError(
                f"CameraIntrinsics principal point (cx, cy) = ({self.cx}, {self.cy}) lies "
                f"outside the {self.width}x{self.height} image"
            )

    @classmethod
    def from_fov(
        cls, width: int, height: int, fov_x_deg: float, fov_y_deg: float
    ) -> CameraIntrinsics:
        """Intrinsics with the principal point at the image centre and the given full FOVs."""
        fx = (width / 2.0) / math.tan(math.radians(fov_x_deg) / 2.0)
        fy = (height / 2.0) / math.tan(math.radians(fov_y_deg) / 2.0)
        return cls(
            fx=fx, fy=fy, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0, width=width, height=height
        )

    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def as_dict(self) -> dict[str, float | int]:
        """The six fields as a dict (JSON-ready); ``CameraIntrinsics(**d)`` rebuilds it."""
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy,
                "width": self.width, "height": self.height}

    def pixel_rays(self) -> np.ndarray:
        """(H, W, 3) ray directions in the camera frame, scaled so that z = 1."""
        u = np.arange(self.width, dtype=np.float64)
        v = np.arange(self.height, dtype=np.float64)
        uu, vv = np.meshgrid(u, v)
        return np.stack(
            [(uu - self.cx) / self.fx, (vv - self.cy) / self.fy, np.ones_like(uu)], axis=-1
        )


def as_pose(pose: Any, name: str = "world_T_camera") -> np.ndarray:
    """``pose`` as a float64 4x4 rigid transform, ValueError unless it is one.

    Accepts anything numeric numpy can read as a 4x4 (lists, float16/float32 arrays); rejects
    strings, non-finite entries, a last row other than (0, 0, 0, 1) and a rotation block that is
    not orthonormal with determinant +1 (a mirror or a scaled frame). A pose that is rigid only
    to its rounding (float16, a few printed digits) is replaced by the nearest rigid one.
    """
    if isinstance(pose, (str, bytes)):
        raise ValueError(f"{name} must be a 4x4 numeric matrix, got a string")
    try:
        raw = np.asarray(pose)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a 4x4 numeric matrix: {exc}") from None
    if raw.dtype.kind not in "fiu":
        raise ValueError(f"{name} must be a 4x4 numeric matrix, got dtype {raw.dtype}")
    if raw.shape != (4, 4):
        raise ValueError(f"{name} must be a 4x4 matrix, got shape {raw.shape}")
    T = raw.astype(np.float64, copy=False)
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{name} must be finite, got {T.tolist()}")
    tol = ROTATION_TOL
    if raw.dtype.kind == "f":
        tol = max(tol, 4.0 * float(np.finfo(raw.dtype).eps))
    if not np.allclose(T[3], (0.0, 0.0, 0.0, 1.0), atol=tol, rtol=0.0):
        raise ValueError(f"{name} must have the last row (0, 0, 0, 1), got {T[3].tolist()}")
    R = T[:3, :3]
    deviation = float(np.abs(R.T @ R - np.eye(3)).max())
    if not deviation <= tol or np.linalg.det(R) < 0:
        raise ValueError(f"{name}[:3, :3] must be a rotation matrix (orthonormal, det +1), "
                         f"got {R.tolist()}")
    if deviation > EXACT_ROTATION_TOL or T[3, :3].any() or T[3, 3] != 1.0:
        # A rounded pose (float16/float32, printed digits): the nearest rigid transform, so
        # that the poses computed from it are rigid too. Exact float64 poses pass unchanged.
        U, _, Vt = np.linalg.svd(R)
        T = T.copy()
        T[:3, :3] = U @ Vt
        T[3] = (0.0, 0.0, 0.0, 1.0)
    return T


def depth_to_world_points(
    depth: Any, intrinsics: CameraIntrinsics, world_T_camera: Any
) -> np.ndarray:
    """World-frame points ``(N, 3)`` float64 of a z-depth image's readings.

    ``depth`` is ``(H, W)`` metres of z-depth along the optical axis (an observation's
    ``"depth"``); pixels with 0, negative or non-finite values (no reading) are left out, the
    rest come in row-major pixel order. Pixel ``(u, v)`` (column, row) at depth ``z`` is the
    camera point ``((u - cx) z / fx, (v - cy) z / fy, z)`` (OpenCV convention, the one
    perception uses), mapped by ``world_T_camera``. With an env::

        cam = info["camera"]
        points = depth_to_world_points(obs["depth"], CameraIntrinsics(**cam["intrinsics"]),
                                       cam["world_T_camera"])
    """
    if not isinstance(intrinsics, CameraIntrinsics):
        raise ValueError(f"intrinsics must be a CameraIntrinsics, got {type(intrinsics).__name__}")
    T = as_pose(world_T_camera)
    z = np.asarray(depth)
    if z.dtype.kind not in "fiu":
        raise ValueError(f"depth must be a numeric (H, W) array of metres, got dtype {z.dtype}")
    if z.shape != (intrinsics.height, intrinsics.width):
        raise ValueError(f"depth must have shape (H, W) = {(intrinsics.height, intrinsics.width)} "
                         f"matching the intrinsics, got {z.shape}")
    z = z.astype(np.float64, copy=False)
    with np.errstate(invalid="ignore"):
        v, u = np.nonzero(np.isfinite(z) & (z > 0))
    d = z[v, u]
    camera = np.stack(
        [(u - intrinsics.cx) * d / intrinsics.fx, (v - intrinsics.cy) * d / intrinsics.fy, d],
        axis=1,
    )
    return camera @ T[:3, :3].T + T[:3, 3]
