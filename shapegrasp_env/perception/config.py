"""Every threshold and weight of the perception pipeline, in one frozen config tree.

Defaults are the paper's values where it gives them (Eppner & Brock 2013, section III) and
otherwise derived from the Barrett BH8-262 (``reference/hardware.md``) or from the sensor noise
of a Kinect-class camera, as each field's comment says. Pixel sizes are given for a 320x240
image and scaled with the image width (``reference_width``), so the same physical
neighbourhood is used at 640x480.

Every numeric field is checked when a config is built (``shapegrasp_env.config.check_fields``):
finite, and positive unless its class's ranges allow zero, negative values or bound it above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from shapegrasp_env.config import (
    FRACTION,
    NON_NEGATIVE,
    POSITIVE,
    ConfigError,
    Range,
    check_fields,
)

AT_LEAST_ONE = Range(ge=1)
ANGLE_DEG = Range(gt=0.0, le=180.0)
"""An angle threshold in (0, 180] degrees."""


@dataclass(frozen=True)
class NormalsConfig:
    """Per-pixel normals and surface variation from box-filtered covariances."""

    # odd box side at 320x240: ~2.4 cm patch at 1 m, enough points for 2 mm noise
    window_px: int = 7
    min_valid_fraction: float = 0.5  # a pixel needs this share of valid neighbours in its window
    reference_width: int = 320  # window_px is for this image width; scaled linearly otherwise

    def __post_init__(self) -> None:
        check_fields(self, {"min_valid_fraction": Range(gt=0.0, le=1.0)}, default=POSITIVE)


@dataclass(frozen=True)
class ThresholdSet:
    """One segmentation of the soup: the paper's predicate on neighbouring pixels o, p."""

    # m at 1 m range, |o_depth - p_depth| < t_depth * max(z, depth_floor)^2: a triangulating
    # sensor's noise and quantization grow with z^2, so a fixed threshold either cuts a far
    # table into confetti or merges a near object with it
    t_depth: float
    t_angle_deg: float  # angle between o_normal and p_normal below this
    t_curvature: float  # surface variation (lambda_min / trace) of o below this

    def __post_init__(self) -> None:
        check_fields(self, {"t_angle_deg": Range(gt=0.0, lt=90.0)}, default=POSITIVE)


@dataclass(frozen=True)
class SegmentationConfig:
    """Segment soup; the paper uses low angle/curvature and high depth thresholds."""

    threshold_sets: tuple[ThresholdSet, ...] = (
        ThresholdSet(t_depth=0.012, t_angle_deg=10.0, t_curvature=0.08),
        ThresholdSet(t_depth=0.018, t_angle_deg=15.0, t_curvature=0.12),
    )
    depth_floor: float = 0.7  # m; below it the depth threshold stays at t_depth * 0.49
    max_segments: int = 40  # per threshold set, the largest first (bounds the fitting time)
    # a looser set's segment overlapping an earlier one this much (IoU) adds nothing
    duplicate_iou: float = 0.8
    min_segment_px: int = 60  # at 320x240: a 2 cm patch at 1 m is ~36 px; smaller is noise
    max_points: int = 128  # points per segment handed to RANSAC (uniform sample)
    # surface variation of an edge (a crease inside the normal window gives ~0.1-0.3, noise
    # on a smooth surface < 0.06 at 1 m): planar faces are grown back over such rims
    edge_curvature: float = 0.1
    max_extent: float = 0.6  # m; larger segments (table tops, walls) fit no descriptor

    def __post_init__(self) -> None:
        check_fields(self, {
            "duplicate_iou": FRACTION,
            "max_points": Range(ge=10),
        }, default=POSITIVE)


@dataclass(frozen=True)
class RansacConfig:
    """Vectorized RANSAC shared by all descriptors."""

    seed: int = 0  # seeds the generator when detect() is not given one
    # sphere/cylinder hypotheses (point pairs) per segment, evaluated as one batch: with
    # >= 50 % inliers the chance that no all-inlier pair is drawn is 0.75^32 = 1e-4
    iterations: int = 32
    plane_iterations: int = 16  # one-point plane hypotheses: 0.5^16 = 2e-5
    inlier_distance: float = 0.008  # m; deliberately large (paper): hand adaptation absorbs it
    inlier_angle_deg: float = 25.0  # normal vs. model normal; rejects points of other surfaces
    min_inlier_ratio: float = 0.4  # below this the model is not a hypothesis at all
    # visibility (segment size / expected image size) at and above which it costs nothing:
    # a segment loses its rim to the curvature test, so even a fully seen primitive is < 1
    visibility_full: float = 0.8
    # a segment much larger than the primitive's expected image is not explained by it:
    # score *= min(1, visibility_max / visibility)
    visibility_max: float = 1.5
    # Curved models must explain the points clearly better than a plane (and planes better
    # than curved models): ratio of robust costs at which the evidence factor is 0 and 1.
    evidence_ratio_none: float = 0.85
    evidence_ratio_full: float = 0.5
    # the same for cylinder vs sphere: sphere cost / cylinder cost at which the cylinder's
    # evidence is 0 and 1 (the cylinder has one parameter more, so it must win clearly)
    cylinder_sphere_ratio_none: float = 1.0
    cylinder_sphere_ratio_full: float = 1.5
    # a segment a plane explains this well (inlier share, RMS residual as a fraction of
    # inlier_distance: 2.8 mm, ~ the noise at 1 m) is flat: no sphere/cylinder is fitted
    flat_inlier_ratio: float = 0.95
    flat_rms_fraction: float = 0.35
    # The plane competes only with curved fits that could become a hypothesis (sphere /
    # cylinder radius and height within their limits; docs/perception.md, "Admissible
    # evidence"). Off (the rule before 2026-12-15), a gently curved lump whose best sphere is
    # too large (r > sphere.max_radius) is no sphere and, its curved cost beating the plane's,
    # no box or disk either: no candidate at all.
    admissible_evidence: bool = True
    # Warm start across frames of a still camera (off by default; perception/warm.py):
    # ``detect(..., previous=...)`` keeps a segment's previous hypotheses when it overlaps a
    # previous segment by ``warm_iou`` (IoU) and the previous primitives' inlier ratio on its
    # points is at most ``warm_ratio_drop`` below the ratio of their fit; only the rest are
    # fitted by RANSAC. The environment refinement starts from the previous coordinates.
    warm_start: bool = False
    warm_iou: float = 0.8
    warm_ratio_drop: float = 0.1

    def __post_init__(self) -> None:
        check_fields(self, {
            "seed": NON_NEGATIVE,
            "warm_iou": FRACTION,
            "warm_ratio_drop": FRACTION,
            "inlier_angle_deg": ANGLE_DEG,
            "min_inlier_ratio": FRACTION,
            "evidence_ratio_none": FRACTION,
            "evidence_ratio_full": FRACTION,
            "flat_inlier_ratio": FRACTION,
        }, default=POSITIVE)


@dataclass(frozen=True)
class SphereConfig:
    """Spherical descriptor; radius bounds from the spherical preshape."""

    enabled: bool = True
    # min: fingertips ~120 deg apart close to ~4 cm apart without meeting -> r >= 0.02 m
    min_radius: float = 0.02
    # max: fingers (0.07 + 0.05 m) from bases ~0.04 m off the palm centre reach past the
    # equator of a ball of r ~ 0.10 m
    max_radius: float = 0.10

    def __post_init__(self) -> None:
        check_fields(self, {}, default=POSITIVE)


@dataclass(frozen=True)
class CylinderConfig:
    """Cylindrical descriptor; radius/height bounds from the cylindrical preshape."""

    enabled: bool = True
    # min: finger 3 and fingers 1/2 interleave when fully closed; thinner than ~1 cm slips
    min_radius: float = 0.01
    # max: 0.12 m fingers must wrap past the axis of the cylinder held against the palm
    max_radius: float = 0.08
    # min height: about one finger width (0.025 m); lower rims are disks or boxes
    min_height: float = 0.025
    # max height: the palm (0.076 m) grasps a section; longer than 0.5 m is a wall or a table
    max_height: float = 0.5
    # axis closer than this to the line of sight: seen end-on, the side surface is a thin
    # ring that fits cylinders of any axis near the ray (and no side approach exists)
    min_view_angle_deg: float = 20.0

    def __post_init__(self) -> None:
        check_fields(self, {"min_view_angle_deg": Range(ge=0.0, lt=90.0)}, default=POSITIVE)


@dataclass(frozen=True)
class BoxConfig:
    """Box descriptor: plane + minimum-area rectangle."""

    enabled: bool = True
    # closing width across the fingers: 2 * max cylinder radius ~ 0.15 m
    max_width: float = 0.15
    # narrower than ~1.5 cm: nothing for the fingers to close on
    min_width: float = 0.015
    # edge along the fingers' closing axis normal: longer than this is a table top or a wall
    max_length: float = 0.35
    rectangularity_exponent: float = 2.0  # sharpens hull/rectangle ratio against disks

    def __post_init__(self) -> None:
        check_fields(self, {"rectangularity_exponent": NON_NEGATIVE}, default=POSITIVE)


@dataclass(frozen=True)
class DiskConfig:
    """Disk descriptor: plane + minimum enclosing circle (spherical preshape, see docs)."""

    enabled: bool = True
    min_radius: float = 0.02  # as the spherical preshape
    # max: approached along its normal the open spherical preshape's fingertips land 6.4 cm
    # (fingers 1/2, pre-closed) and 8.3 cm (finger 3) from the palm axis and must land beyond
    # the rim to close on it from outside. Chosen on generated objects (procedural_seed 7,
    # 80 table episodes, docs/robot.md): of 43 disk candidate trials, every hold had a
    # perceived r <= 0.078 m; the 18 above 0.079 m all failed (no_contact: fingertips on the
    # face). Was 0.12.
    max_radius: float = 0.08
    circularity_exponent: float = 2.0  # sharpens hull/circle ratio against boxes

    def __post_init__(self) -> None:
        check_fields(self, {"circularity_exponent": NON_NEGATIVE}, default=POSITIVE)


@dataclass(frozen=True)
class PregraspConfig:
    """Hand placement: palm centre on the approach ray, standoff in front of the surface."""

    standoff: float = 0.015  # m between the primitive's surface and the palm at closing start
    # m: sphere pre-grasps put the palm centre this far toward fingers 1/2 (hand +x) of the
    # approach ray through the centre: the spherical preshape's three closing lines meet
    # 14 mm toward finger 3 of the palm centre (Barrett DH layout, docs/robot.md)
    spherical_offset_x: float = 0.014
    # m between a disk's face and the palm: approached along the normal, the open fingertips
    # (12.4 cm from the palm, docs/robot.md) reach 5.4 cm past the face, around the rim of a
    # lid or a flat tape roll down to the support, and close on the rim from outside. At the
    # 1.5 cm standoff they met the table with the palm > 10 cm short of the pre-grasp (every
    # disk trial a collision); measured on the table env, palm 4/5.5/7/8.5/10 cm off the
    # face: 1/1/3/3/2 of 7 disk trials succeed (jar lid, flat tape roll; docs/perception.md)
    disk_standoff: float = 0.07
    min_score: float = 0.05  # pre-grasps scoring less are dropped
    max_pregrasps: int = 40  # keep at most this many per frame (best first)

    def __post_init__(self) -> None:
        check_fields(self, {
            "standoff": NON_NEGATIVE,
            "disk_standoff": NON_NEGATIVE,
            "spherical_offset_x": Range(ge=-0.05, le=0.05),
            "min_score": FRACTION,
        }, default=POSITIVE)


@dataclass(frozen=True)
class RefineConfig:
    """Shape match with the environment (paper's Fig. 4 and its objective)."""

    enabled: bool = True  # refine_with_environment: off for the ablation
    weight: float = 3.0  # w: environment match vs. distance from the region origin
    # d(g_position, 0): cost per unit of region coordinate (rad; m for shifts)
    angle_cost: float = 0.4  # per rad: 90 deg costs 0.63 < w when the table fills the volume
    shift_cost: float = 10.0  # per m along a cylinder's axis: 4 cm cost as much as 57 deg
    max_angle_deg: float = 90.0  # region bound around the nominal approach
    # closing volume in the hand frame (m): fingers sweep x in [-half_x, half_x],
    # y in [-half_y, half_y] (finger width), z in [-z_behind, z_reach] from the palm
    volume_half_x: float = 0.10  # finger bases 0.025-0.05 m + 0.07 m inner link
    volume_half_y: float = 0.04  # palm 0.076 m wide / 2
    volume_z_behind: float = 0.0
    volume_z_extra: float = 0.03  # beyond the primitive's far side: fingertips overshoot
    # ... but never beyond the open fingertips' reach from the palm (docs/robot.md: 12.4 cm):
    # a 14 cm ball's volume would otherwise reach 18.5 cm and count table the fingers never
    # touch (it picked approaches from the far side of the table for 13-14 cm balls)
    volume_z_max: float = 0.124
    grid_steps: int = 5  # coarse grid per angle (45 deg apart over +-90) before the local search
    local_evaluations: int = 8  # objective evaluations of the bounded Powell search
    max_refined: int = 4  # refine only the best sphere/cylinder candidates of a frame
    crop_stride: int = 3  # pixel stride of the point cloud used for the volume tests

    def __post_init__(self) -> None:
        check_fields(self, {
            "weight": NON_NEGATIVE,
            "angle_cost": NON_NEGATIVE,
            "shift_cost": NON_NEGATIVE,
            "max_angle_deg": ANGLE_DEG,
            "volume_z_behind": NON_NEGATIVE,
            "volume_z_extra": NON_NEGATIVE,
            "grid_steps": Range(ge=2),
            "local_evaluations": NON_NEGATIVE,
            "max_refined": NON_NEGATIVE,
        }, default=POSITIVE)


@dataclass(frozen=True)
class AccessibilityConfig:
    """Free space along the approach: sweep the hand box back from the pre-grasp pose."""

    enabled: bool = True
    stride: int = 4  # pixel stride of the point cloud swept (at 320x240, scaled)
    sweep_length: float = 0.25  # m behind the palm (the arm's approach starts 10 cm back)
    half_x: float = 0.06  # palm 0.076 m + finger knuckles
    half_y: float = 0.04  # palm 0.046 m + margin
    front_margin: float = 0.005  # points this close in front of the palm still count
    # colliding points are counted as 320x240 pixels: ~30 px is a 1.5 cm patch at 0.8 m,
    # a real obstacle; single flying pixels at silhouettes must not veto a grasp
    collision_scale: float = 30.0  # score *= exp(-colliding / collision_scale)
    max_collisions: int = 150  # reject above this many colliding pixels

    def __post_init__(self) -> None:
        check_fields(self, {
            "front_margin": NON_NEGATIVE,
            "max_collisions": NON_NEGATIVE,
        }, default=POSITIVE)


@dataclass(frozen=True)
class TrackingConfig:
    """Association of pre-grasps across frames; the paper keeps those seen at >= ~3 Hz."""

    min_rate_hz: float = 3.0
    window_s: float = 1.0  # rate = hits in the last window_s / window_s
    max_position_distance: float = 0.03  # m between palm positions of one track
    max_angle_deg: float = 20.0  # between approach directions (and closing axes)
    max_age_s: float = 1.5  # forget tracks not seen for this long

    def __post_init__(self) -> None:
        check_fields(self, {
            "min_rate_hz": NON_NEGATIVE,
            "max_angle_deg": ANGLE_DEG,
        }, default=POSITIVE)


@dataclass(frozen=True)
class CentroidConfig:
    """The support plane (also used to drop descriptor fits of the table itself) and the
    paper's centroid baseline: approach the largest cluster's centroid."""

    enabled: bool = True  # compute the centroid candidate in detect()
    plane_distance: float = 0.01  # m; points this close to the support plane are the plane
    min_support_fraction: float = 0.2  # a plane holding less of the points is no support
    # a box/disk face this parallel to the support and within plane_distance of it is the
    # support surface (e.g. a strip of table cut off by a dropout band), not an object
    coplanar_angle_deg: float = 15.0
    stride: int = 2  # pixel stride (at 320x240, scaled) of the clustered image
    plane_iterations: int = 48
    min_cluster_px: int = 60
    depth_jump: float = 0.03  # m; neighbouring pixels farther apart are different clusters
    sample_points: int = 800  # points for the support-plane RANSAC

    def __post_init__(self) -> None:
        check_fields(self, {
            "min_support_fraction": FRACTION,
            "coplanar_angle_deg": Range(ge=0.0, lt=90.0),
            "sample_points": Range(ge=3),
        }, default=POSITIVE)


@dataclass(frozen=True)
class PerceptionConfig:
    """The whole pipeline."""

    normals: NormalsConfig = field(default_factory=NormalsConfig)
    segmentation: SegmentationConfig = field(default_factory=SegmentationConfig)
    ransac: RansacConfig = field(default_factory=RansacConfig)
    sphere: SphereConfig = field(default_factory=SphereConfig)
    cylinder: CylinderConfig = field(default_factory=CylinderConfig)
    box: BoxConfig = field(default_factory=BoxConfig)
    disk: DiskConfig = field(default_factory=DiskConfig)
    pregrasp: PregraspConfig = field(default_factory=PregraspConfig)
    refine: RefineConfig = field(default_factory=RefineConfig)
    accessibility: AccessibilityConfig = field(default_factory=AccessibilityConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    centroid: CentroidConfig = field(default_factory=CentroidConfig)
    max_depth: float = 3.5  # m; readings beyond the sensor's range are dropped
    min_depth: float = 0.2  # m

    def __post_init__(self) -> None:
        check_fields(self, default=POSITIVE)
        _check(self)

    @property
    def refine_with_environment(self) -> bool:
        """The ablation switch (``refine.enabled``)."""
        return self.refine.enabled


def _check(c: PerceptionConfig) -> None:
    """Reject values that would make the pipeline meaningless, naming the key."""
    def need(ok: bool, key: str, what: str) -> None:
        if not ok:
            raise ConfigError.at(key, what)

    need(c.normals.window_px >= 3 and c.normals.window_px % 2 == 1, "normals.window_px",
         "must be an odd integer >= 3")
    need(0.0 < c.normals.min_valid_fraction <= 1.0, "normals.min_valid_fraction",
         "must be in (0, 1]")
    need(len(c.segmentation.threshold_sets) >= 1, "segmentation.threshold_sets", "needs one set")
    for i, t in enumerate(c.segmentation.threshold_sets):
        need(t.t_depth > 0 and 0 < t.t_angle_deg < 90 and t.t_curvature > 0,
             f"segmentation.threshold_sets[{i}]", "thresholds must be positive, angle < 90 deg")
    need(c.segmentation.max_points >= 10, "segmentation.max_points", "must be >= 10")
    need(c.ransac.iterations >= 1, "ransac.iterations", "must be >= 1")
    need(c.ransac.plane_iterations >= 1, "ransac.plane_iterations", "must be >= 1")
    need(c.ransac.inlier_distance > 0, "ransac.inlier_distance", "must be > 0")
    need(0.0 < c.ransac.evidence_ratio_full < c.ransac.evidence_ratio_none <= 1.0,
         "ransac.evidence_ratio_full", "need 0 < evidence_ratio_full < evidence_ratio_none <= 1")
    for name in ("sphere", "cylinder", "disk"):
        sub = getattr(c, name)
        need(0 < sub.min_radius < sub.max_radius, f"{name}.min_radius", "need 0 < min < max radius")
    need(0 < c.cylinder.min_height < c.cylinder.max_height, "cylinder.min_height",
         "need 0 < min < max height")
    need(0 < c.box.min_width < c.box.max_width <= c.box.max_length, "box.min_width",
         "need 0 < min_width < max_width <= max_length")
    need(c.pregrasp.standoff >= 0, "pregrasp.standoff", "must be >= 0")
    need(c.pregrasp.disk_standoff >= 0, "pregrasp.disk_standoff", "must be >= 0")
    need(c.refine.volume_z_max > 0, "refine.volume_z_max", "must be > 0")
    need(abs(c.pregrasp.spherical_offset_x) <= 0.05, "pregrasp.spherical_offset_x",
         "must be within +-0.05 m (the palm is 0.1 m wide)")
    need(0 < c.refine.max_angle_deg <= 180, "refine.max_angle_deg", "must be in (0, 180]")
    need(c.refine.grid_steps >= 2, "refine.grid_steps", "must be >= 2")
    need(c.refine.crop_stride >= 1, "refine.crop_stride", "must be >= 1")
    need(c.tracking.min_rate_hz >= 0 and c.tracking.window_s > 0, "tracking.window_s",
         "window must be > 0 and rate >= 0")
    need(0 < c.min_depth < c.max_depth, "min_depth", "need 0 < min_depth < max_depth")


def scaled_px(value_px: int, width: int, reference_width: int, odd: bool = False) -> int:
    """A pixel size given at ``reference_width`` scaled to an image ``width``."""
    v = max(1, int(round(value_px * width / reference_width)))
    if odd and v % 2 == 0:
        v += 1
    return v


def scaled_area_px(value_px: int, width: int, reference_width: int) -> int:
    """A pixel-count threshold given at ``reference_width`` scaled with the image area."""
    return max(1, int(math.ceil(value_px * (width / reference_width) ** 2)))
