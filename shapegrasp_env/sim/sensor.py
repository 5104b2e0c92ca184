"""The wrist depth sensor: an Asus Xtion rendered by ray casting, with its noise.

No GPU or OpenGL context is needed: depth comes from ``mujoco.mj_multiRay`` against the
scene's collision geoms (what the fingers can touch is what the sensor sees), then the
structured-light noise model is applied. The parts, each its own module:

- :mod:`shapegrasp_env.sim.raycast`: the ray model (which geoms the rays can hit, a private
  model culled to the view each frame, the casting);
- :mod:`shapegrasp_env.sim.coarse_grid`: the coarse-to-fine casting of an image (a grid,
  planar faces interpolated exactly, guards for what could hide between grid samples);
- :mod:`shapegrasp_env.sim.noise`: the noise model;
- this module: the configuration and the capture (camera pose, ideal image, noise).

See docs/sensor.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from shapegrasp_env.config import NON_NEGATIVE, check_fields
from shapegrasp_env.perception.camera import CameraIntrinsics
from shapegrasp_env.sim.camera_frames import camera_pose_opencv
from shapegrasp_env.sim.coarse_grid import CoarseGrid
from shapegrasp_env.sim.noise import DepthNoise, NoiseParams
from shapegrasp_env.sim.raycast import RayModel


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
        check_fields(self, default=NON_NEGATIVE)  # finite numbers (shapegrasp_env/config.py)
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
        self.config = cfg = config or SensorConfig()
        self.intrinsics = cfg.intrinsics()
        self.camera_id = -1
        exclude_body = -1
        if camera is not None:
            self.camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if self.camera_id < 0:
                names = [model.camera(i).name for i in range(model.ncam)]
                raise ValueError(f"no camera named {camera!r} in the model; cameras: {names}")
            if cfg.exclude_camera_body:
                exclude_body = int(model.cam_bodyid[self.camera_id])
        self.rays = RayModel(
            model, self.intrinsics, self._groups(model), exclude_body, 2.0 * cfg.coarse_stride + 1.0
        )
        self.grid = CoarseGrid(self.intrinsics, cfg.coarse_stride, cfg.max_range)
        self.noise = DepthNoise(
            cfg.noise_params, cfg.width, cfg.height, self.intrinsics.fx, cfg.baseline_m,
            cfg.min_range, cfg.max_range,
        )  # fmt: skip

    def _groups(self, model: mujoco.MjModel) -> np.ndarray:
        groups = self.config.geom_groups
        if groups is None:
            collides = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
            groups = tuple(sorted({int(g) for g in model.geom_group[collides] if 0 <= g < 6}))
        mask = np.zeros(6, dtype=np.uint8)
        mask[list(groups)] = 1
        return mask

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
        cfg = self.config
        image = self._cast(data, pose)
        shape = (cfg.height, cfg.width)
        d = image.depth.reshape(shape)
        if cfg.noise:
            cos = image.cos_incidence.reshape(shape)
            depth = self.noise.apply(d, cos, rng, overwrite=True)  # scratch images
        else:
            depth = np.where((d >= cfg.min_range) & (d <= cfg.max_range), d, np.float32(0.0))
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
        image = self._cast(data, np.asarray(world_T_camera, dtype=np.float64))
        shape = (self.config.height, self.config.width)
        return IdealDepth(
            image.depth.reshape(shape).copy(),
            image.geom_ids().reshape(shape),
            image.cos_incidence.reshape(shape).copy(),
            image.rays_cast,
        )

    def _cast(self, data: mujoco.MjData, world_T_camera: np.ndarray):
        R, p = world_T_camera[:3, :3], np.ascontiguousarray(world_T_camera[:3, 3])
        return self.grid.cast_image(self.rays, data, p, R)
