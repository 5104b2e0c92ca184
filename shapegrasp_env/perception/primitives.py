"""Shape primitives (world or camera frame) and the goodness of their fit."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class FitQuality:
    """Why a primitive scored what it scored (each term in [0, 1])."""

    inlier_ratio: float  # share of the segment's points explained by the model
    visibility: float  # segment size / expected image size of the primitive (sphere, cylinder)
    shape_ratio: float  # rectangularity (box) or circularity (disk); 1 for sphere/cylinder
    evidence: float  # curved-vs-plane model selection term (see docs/perception.md)
    score: float  # the descriptor's goodness, product of the terms above
    segment_id: int = -1
    threshold_set: int = -1
    n_pixels: int = 0


@dataclass(frozen=True)
class SpherePrimitive:
    center: np.ndarray
    radius: float
    kind: str = "sphere"

    def transformed(self, T: np.ndarray) -> SpherePrimitive:
        return SpherePrimitive(center=_pt(T, self.center), radius=self.radius)


@dataclass(frozen=True)
class CylinderPrimitive:
    center: np.ndarray  # mid-point of the visible extent along the axis
    axis: np.ndarray  # unit
    radius: float
    height: float
    kind: str = "cylinder"

    def transformed(self, T: np.ndarray) -> CylinderPrimitive:
        return CylinderPrimitive(center=_pt(T, self.center), axis=T[:3, :3] @ self.axis,
                                 radius=self.radius, height=self.height)


@dataclass(frozen=True)
class BoxPrimitive:
    """One visible box face: ``rotation`` columns are the two edge directions and the outward
    face normal; ``size`` = (edge 1, edge 2, depth). The depth is not observed from one face
    and is 0; ``center`` is the face centre."""

    center: np.ndarray
    rotation: np.ndarray
    size: np.ndarray
    kind: str = "box"

    def transformed(self, T: np.ndarray) -> BoxPrimitive:
        return BoxPrimitive(center=_pt(T, self.center), rotation=T[:3, :3] @ self.rotation,
                            size=self.size.copy())

    @property
    def normal(self) -> np.ndarray:
        return self.rotation[:, 2]


@dataclass(frozen=True)
class DiskPrimitive:
    center: np.ndarray
    normal: np.ndarray  # unit, out of the visible face
    radius: float
    kind: str = "disk"

    def transformed(self, T: np.ndarray) -> DiskPrimitive:
        return DiskPrimitive(center=_pt(T, self.center), normal=T[:3, :3] @ self.normal,
                             radius=self.radius)


@dataclass(frozen=True)
class ClusterPrimitive:
    """The centroid baseline's object: a point cluster above the support plane."""

    center: np.ndarray  # centroid of the cluster's points
    n_points: int
    extent: np.ndarray = field(default_factory=lambda: np.zeros(3))  # axis-aligned size
    kind: str = "cluster"

    def transformed(self, T: np.ndarray) -> ClusterPrimitive:
        return ClusterPrimitive(center=_pt(T, self.center), n_points=self.n_points,
                                extent=self.extent.copy())


Primitive = SpherePrimitive | CylinderPrimitive | BoxPrimitive | DiskPrimitive | ClusterPrimitive


def _pt(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    return T[:3, :3] @ np.asarray(p, float) + T[:3, 3]
