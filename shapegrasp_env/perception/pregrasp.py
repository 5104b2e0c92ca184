"""Pre-grasps from primitives, and the pre-grasp regions of the paper's Fig. 3.

Hand frame (docs/robot.md, "Hand frame"): origin at the palm centre, +z the approach
direction (out of the palm), +x from finger 3 toward the fingers 1/2 side; y = z x x.

```
   view along +z (from behind the palm, looking where it approaches; z into the page)

                        o  finger 1
   finger 3  o ----+------------> +x     CYLINDRICAL: fingers 1/2 side by side opposite
                   |    o  finger 2      finger 3, all curling in the x-z plane: a grasped
                   v +y                  cylinder's axis lies along hand y
                                         SPHERICAL: fingers 1/2 spread, the three ~120 deg
                                         apart around z, approach toward the centre
```

Every pre-grasp lives in a region parametrised by curvilinear coordinates ``q`` with the
nominal pose at ``q = 0`` (paper, Fig. 3):
- cylinder: (angle around the axis, shift along the axis) at fixed radius;
- sphere: two angles (rotation of the approach about the hand x and y axes through the
  centre), i.e. spherical coordinates at fixed radius;
- box: one translation along hand y (the edges the fingers do not close across);
- disk: one rotation about the disk normal (the approach axis).
The palm sits on the approach ray, ``standoff`` in front of the primitive's surface; for the
sphere strategy it is moved ``spherical_offset_x`` toward fingers 1/2 (hand +x), where the
spherical preshape's closing lines meet the object centre (docs/robot.md).
All computations here are in the camera frame; the pipeline maps results to the world.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from shapegrasp_env.perception.config import PerceptionConfig
from shapegrasp_env.perception.primitives import (
    BoxPrimitive,
    CylinderPrimitive,
    DiskPrimitive,
    FitQuality,
    Primitive,
    SpherePrimitive,
)
from shapegrasp_env.perception.vec import cross, norm

_EYE3, _EYE4 = np.eye(3), np.eye(4)  # read-only: np.eye per call costs more than the math
_EYE3.flags.writeable = _EYE4.flags.writeable = False

STRATEGIES = ("sphere", "cylinder", "box", "disk", "centroid")
PRESHAPES = {"sphere": "spherical", "cylinder": "cylindrical", "box": "cylindrical",
             "disk": "spherical", "centroid": "spherical"}


@dataclass(frozen=True)
class Region:
    """A pre-grasp region: ``pose(q)`` for ``q`` within ``bounds`` (q = 0 is nominal)."""

    kind: str  # "cylindrical" | "spherical" | "translation" | "rotation"
    origin: np.ndarray  # centre of the coordinate system (primitive centre)
    base_rotation: np.ndarray  # 3x3 hand orientation at q = 0 (columns x, y, z)
    offset: float  # distance from origin to the palm along -z at q = 0
    bounds: tuple[tuple[float, float], ...]
    axis: np.ndarray | None = None  # cylinder axis / translation direction / rotation axis
    x_offset: float = 0.0  # palm this far along hand +x of the approach ray (grasp centre)

    def pose(self, q) -> np.ndarray:
        """4x4 hand pose at region coordinates ``q``."""
        q = np.atleast_1d(np.asarray(q, float))
        R = self.base_rotation
        shift = np.zeros(3)
        if not q.any():
            pass
        elif self.kind == "cylindrical":
            R = _rotation(self._axis_terms, q[0]) @ R
            shift = q[1] * self.axis if len(q) > 1 else shift
        elif self.kind == "spherical":
            R = _rotation(self._x_terms, q[0]) @ _rotation(self._y_terms, q[1]) @ R
        elif self.kind == "translation":
            shift = q[0] * self.axis
        elif self.kind == "rotation":
            R = _rotation(self._axis_terms, q[0]) @ R
        T = _EYE4.copy()
        T[:3, :3] = R
        T[:3, 3] = self.origin + shift - self.offset * R[:, 2] + self.x_offset * R[:, 0]
        return T

    def poses(self, qs: np.ndarray) -> np.ndarray:
        """(G, 4, 4) hand poses for (G, dim) region coordinates (vectorized ``pose``)."""
        qs = np.asarray(qs, float).reshape(len(qs), -1)
        G = len(qs)
        R0 = self.base_rotation
        shift = np.zeros((G, 3))
        if self.kind == "cylindrical":
            R = _rotations(self._axis_terms, qs[:, 0]) @ R0
            if qs.shape[1] > 1:
                shift = qs[:, 1:2] * self.axis
        elif self.kind == "spherical":
            R = _rotations(self._x_terms, qs[:, 0]) @ _rotations(self._y_terms, qs[:, 1]) @ R0
        elif self.kind == "translation":
            R = np.broadcast_to(R0, (G, 3, 3)).copy()
            shift = qs[:, 0:1] * self.axis
        else:
            R = _rotations(self._axis_terms, qs[:, 0]) @ R0
        T = np.empty((G, 4, 4))
        T[:, 3] = _EYE4[3]
        T[:, :3, :3] = R
        T[:, :3, 3] = (self.origin + shift - self.offset * R[:, :, 2]
                       + self.x_offset * R[:, :, 0])
        return T

    # Rodrigues terms of the region's rotation axes, once per region (refinement evaluates
    # many poses of one region)
    @cached_property
    def _axis_terms(self) -> tuple[np.ndarray, np.ndarray]:
        return _rodrigues_terms(self.axis)

    @cached_property
    def _x_terms(self) -> tuple[np.ndarray, np.ndarray]:
        return _rodrigues_terms(self.base_rotation[:, 0])

    @cached_property
    def _y_terms(self) -> tuple[np.ndarray, np.ndarray]:
        return _rodrigues_terms(self.base_rotation[:, 1])

    def distances(self, qs: np.ndarray) -> np.ndarray:
        """(G, 2) angular and linear distances from the origin (vectorized ``distance``)."""
        qs = np.asarray(qs, float).reshape(len(qs), -1)
        out = np.zeros((len(qs), 2))
        if self.kind == "cylindrical":
            out[:, 0] = np.abs(qs[:, 0])
            if qs.shape[1] > 1:
                out[:, 1] = np.abs(qs[:, 1])
        elif self.kind == "spherical":
            out[:, 0] = np.hypot(qs[:, 0], qs[:, 1])
        elif self.kind == "translation":
            out[:, 1] = np.abs(qs[:, 0])
        else:
            out[:, 0] = np.abs(qs[:, 0])
        return out

    def distance(self, q) -> tuple[float, float]:
        """(angular, linear) distance of ``q`` from the region origin, for d(g_position, 0)."""
        q = np.atleast_1d(np.asarray(q, float))
        if self.kind == "cylindrical":
            return abs(q[0]), abs(q[1]) if len(q) > 1 else 0.0
        if self.kind == "spherical":
            return float(np.hypot(q[0], q[1])), 0.0
        if self.kind == "translation":
            return 0.0, abs(q[0])
        return abs(q[0]), 0.0


@dataclass
class PreGrasp:
    """One pre-grasp: strategy, preshape, score in [0, 1], 4x4 world_T_hand, primitive."""

    strategy: str
    score: float
    preshape: str
    pose: np.ndarray
    primitive: Primitive
    quality: FitQuality | None = None
    region: Region | None = None  # in the same frame as ``pose``
    region_coords: tuple[float, ...] = ()  # where in the region ``pose`` lies (refinement)
    g_points: int = 0  # environment points in the closing volume at ``pose``
    g_maxpoints: float = 0.0
    e_surface: np.ndarray | None = None  # their mean normal (None without points)
    refined: bool = False  # the environment moved the pose away from the region origin
    collisions: int = 0  # depth points hit by sweeping the hand along the approach
    accessibility: float = 1.0  # factor applied to the score (1 = free)
    segment_id: int = -1
    extras: dict = field(default_factory=dict)

    @property
    def approach(self) -> np.ndarray:
        """Unit approach direction (hand +z)."""
        return self.pose[:3, 2]

    @property
    def position(self) -> np.ndarray:
        """Palm centre."""
        return self.pose[:3, 3]


def _rodrigues_terms(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """K, the cross-product matrix of the unit ``axis``, and K @ K: the rotation by t about
    the axis is I + sin(t) K + (1 - cos(t)) K @ K."""
    a = np.asarray(axis, float)
    a = a / norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return K, K @ K


def _rotation(terms: tuple[np.ndarray, np.ndarray], angle: float) -> np.ndarray:
    """Rodrigues rotation by ``angle`` from an axis's ``_rodrigues_terms``."""
    K, KK = terms
    return _EYE3 + np.sin(angle) * K + (1 - np.cos(angle)) * KK


def _rotations(terms: tuple[np.ndarray, np.ndarray], angles: np.ndarray) -> np.ndarray:
    """(G, 3, 3) Rodrigues rotations by each angle from an axis's ``_rodrigues_terms``."""
    K, KK = terms
    ang = np.asarray(angles, float)[:, None, None]
    return _EYE3 + np.sin(ang) * K + (1 - np.cos(ang)) * KK


def _frame(z: np.ndarray, y_hint: np.ndarray) -> np.ndarray:
    """Right-handed rotation with columns (x, y, z), y as close to ``y_hint`` as possible."""
    z = z / norm(z)
    y = y_hint - (y_hint @ z) * z
    if norm(y) < 1e-6:
        y = cross(z, [1.0, 0, 0]) if abs(z[0]) < 0.9 else cross(z, [0, 1.0, 0])
    y = y / norm(y)
    x = cross(y, z)
    return np.array((x, y, z)).T.copy()  # columns x, y, z (C order, as np.stack gives)


def _horizontal_x(z: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rotation with approach ``z`` and hand x horizontal (the palm's short side, y, then
    lies as vertical as it can: less of the hand sweeps into a support surface)."""
    x = cross(z, up)
    if norm(x) < 1e-6:
        x = cross(z, [1.0, 0, 0]) if abs(z[0]) < 0.9 else cross(z, [0, 1.0, 0])
    x /= norm(x)
    return _frame(z, cross(z, x))


def pregrasps_for(primitive: Primitive, quality: FitQuality, up: np.ndarray,
                  config: PerceptionConfig) -> list[PreGrasp]:
    """Nominal pre-grasps (camera frame, camera at the origin) with their regions."""
    standoff = config.pregrasp.standoff
    max_angle = np.radians(config.refine.max_angle_deg)
    out: list[PreGrasp] = []

    def make(strategy: str, region: Region) -> PreGrasp:
        return PreGrasp(strategy=strategy, score=quality.score, preshape=PRESHAPES[strategy],
                        pose=region.pose(np.zeros(len(region.bounds))), primitive=primitive,
                        quality=quality, region=region,
                        region_coords=tuple(0.0 for _ in region.bounds),
                        segment_id=quality.segment_id)

    if isinstance(primitive, SpherePrimitive):
        c = primitive.center
        R = _horizontal_x(c / norm(c), up)
        out.append(make("sphere", Region("spherical", c, R, primitive.radius + standoff,
                                         ((-max_angle, max_angle), (-max_angle, max_angle)),
                                         x_offset=config.pregrasp.spherical_offset_x)))
    elif isinstance(primitive, CylinderPrimitive):
        c, u = primitive.center, primitive.axis
        view = c - (c @ u) * u  # camera -> axis, orthogonal to the axis
        if norm(view) < 1e-6:
            return out  # looking straight down the axis: no side to approach
        z = view / norm(view)
        half = max(0.0, primitive.height / 2 - config.refine.volume_half_y)
        for sign in (1.0, -1.0):  # thumb left / right: rotated 180 deg about z
            R = _frame(z, sign * u)
            out.append(make("cylinder", Region("cylindrical", c, R, primitive.radius + standoff,
                                               ((-max_angle, max_angle), (-half, half)), axis=u)))
    elif isinstance(primitive, BoxPrimitive):
        n = primitive.normal
        z = -n
        for k in (0, 1):  # fingers close across edge pair k: hand y along the other edges
            along = primitive.rotation[:, 1 - k]
            width, length = primitive.size[k], primitive.size[1 - k]
            if width > config.box.max_width:
                continue
            half = max(0.0, length / 2 - config.refine.volume_half_y)
            for sign in (1.0, -1.0):
                R = _frame(z, sign * along)
                out.append(make("box", Region("translation", primitive.center, R, standoff,
                                              ((-half, half),), axis=R[:, 1])))
    elif isinstance(primitive, DiskPrimitive):
        z = -primitive.normal
        R = _horizontal_x(z, up)
        out.append(make("disk", Region("rotation", primitive.center, R,
                                       config.pregrasp.disk_standoff,
                                       ((-np.pi, np.pi),), axis=z)))
    return out
