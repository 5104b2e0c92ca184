"""The issue's checks on noisy synthetic table scenes seen from 0.5-1.0 m."""

import numpy as np
import pytest
from synthetic_depth import INTRINSICS, frame, matches, ray_miss

from shapegrasp_env.config import replace
from shapegrasp_env.perception import PerceptionConfig, PerceptionPipeline

PIPE = PerceptionPipeline()
KIND = {"ball": "sphere", "upright": "cylinder", "lying": "cylinder", "box": "box",
        "disk": "disk"}
PRESHAPE = {"sphere": "spherical", "cylinder": "cylindrical", "box": "cylindrical",
            "disk": "spherical"}
# (distance m, elevation deg, azimuth deg): near, middle and far end of the range
VIEWS = [(0.55, 40.0, 20.0), (0.75, 50.0, 110.0), (0.95, 45.0, 200.0)]


@pytest.mark.parametrize("view", VIEWS, ids=lambda v: f"{v[0]}m-el{v[1]:.0f}")
@pytest.mark.parametrize("name", list(KIND))
def test_right_descriptor_with_right_parameters(name, view):
    depth, T, truth = frame(name, *view, seed=int(view[0] * 100 + view[1]))
    det = PIPE.detect(depth, INTRINSICS, T)
    kind = KIND[name]
    mine = det.by_strategy(kind)
    assert mine, f"no {kind} pre-grasp; got {[p.strategy for p in det.pregrasps]}"
    best = mine[0]
    assert all(matches(best.primitive, truth).values()), matches(best.primitive, truth)
    if name != "upright":
        # an upright can's cap is a fine disk/box (grasp from the top): only "found" there
        assert det.pregrasps[0].strategy == kind
    for pg in mine:
        assert pg.preshape == PRESHAPE[kind]
        assert 0.0 <= pg.score <= 1.0
    # the approach ray of the nominal pose passes through the primitive's centre (sphere: the
    # ray through the spherical preshape's closing centre, spherical_offset_x behind the palm)
    x_offset = PIPE.config.pregrasp.spherical_offset_x if kind == "sphere" else 0.0
    origin = best.position - x_offset * best.pose[:3, 0]
    assert ray_miss(best.primitive.center, origin, best.approach) < 0.02
    assert ray_miss(truth.center, origin, best.approach) < 0.03 or kind == "box"


def test_cylinder_pregrasps_are_thumb_left_and_right():
    depth, T, _ = frame("upright", 0.7, 35.0, 60.0, seed=4)
    pgs = PIPE.detect(depth, INTRINSICS, T).by_strategy("cylinder")
    a, b = pgs[0], next(p for p in pgs[1:] if p.segment_id == pgs[0].segment_id)
    axis = a.primitive.axis
    for p in (a, b):  # cylinder axis along hand y, approach orthogonal to it
        assert abs(p.pose[:3, 1] @ axis) > 0.99 and abs(p.pose[:3, 2] @ axis) < 0.05
    rel = a.pose[:3, :3].T @ b.pose[:3, :3]  # b = a rotated 180 deg about hand z
    assert np.allclose(rel, np.diag([-1.0, -1.0, 1.0]), atol=1e-6)
    assert np.allclose(a.position, b.position)


def test_box_pregrasps_close_across_parallel_edges():
    depth, T, _ = frame("box", 0.7, 50.0, 30.0, seed=5)
    det = PIPE.detect(depth, INTRINSICS, T)
    best = det.by_strategy("box")[0]
    same = [p for p in det.by_strategy("box") if p.primitive is best.primitive
            or np.allclose(p.primitive.center, best.primitive.center)]
    assert len(same) == 4  # two along each pair of edges (both faces' widths are graspable)
    rot = best.primitive.rotation
    for p in same:
        assert p.approach @ rot[:, 2] < -0.99  # toward the face
        assert max(abs(p.pose[:3, 1] @ rot[:, 0]), abs(p.pose[:3, 1] @ rot[:, 1])) > 0.99


def _lying(refine: bool, accessibility: bool = True):
    cfg = replace(PerceptionConfig(), {"refine": {"enabled": refine},
                                       "accessibility": {"enabled": accessibility}})
    # seen from the side, 15 deg above the table: the nominal pose approaches horizontally
    depth, T, truth = frame("lying", 0.7, 15.0, 90.0, seed=7)
    return PerceptionPipeline(cfg).detect(depth, INTRINSICS, T).by_strategy("cylinder")


def test_lying_cylinder_refined_to_approach_from_above():
    down = np.array([0.0, 0.0, -1.0])
    on = _lying(True)[0]
    nominal = _lying(False, accessibility=False)[0]
    # from above: within 45 deg of straight down, and far steeper than the side approach
    assert on.refined and on.approach @ down > np.cos(np.radians(45))
    assert np.degrees(np.arccos(nominal.approach @ down) - np.arccos(on.approach @ down)) > 25
    assert 0 < on.g_points <= on.g_maxpoints and on.e_surface is not None
    assert on.e_surface[2] > 0.9  # the table's normal
    assert ray_miss(on.primitive.center, on.position, on.approach) < 0.02  # still aimed at it
    # refinement off: no pose from above; the nominal (side) pose sweeps the hand through the
    # table, so accessibility rejects it, and without accessibility it is still horizontal
    assert all(p.approach @ down < np.sin(np.radians(30)) for p in _lying(False))
    assert not nominal.refined and abs(nominal.approach @ down) < np.sin(np.radians(30))


def test_refinement_leaves_objects_away_from_surfaces_alone():
    # a ball far above a table: nothing but the ball in the closing volume
    from synthetic_depth import Sphere, camera_on_sphere, render_depth, table_scene
    T = camera_on_sphere((0, 0, 0.4), 0.7, 10.0, 0.0)
    depth = render_depth([table_scene(), Sphere((0, 0, 0.4), 0.04)], INTRINSICS, T,
                         np.random.default_rng(2))
    pg = PIPE.detect(depth, INTRINSICS, T).by_strategy("sphere")[0]
    assert not pg.refined and pg.g_points == 0


@pytest.mark.parametrize("radius", [0.065, 0.07])
def test_big_ball_is_not_approached_from_the_far_side(radius):
    """A 13-14 cm ball on a table seen from 35 deg: the closing volume ends at the open
    fingertips' reach, so table beyond it (seen past the ball) must not pull the approach
    over the top to the far side (an 18.5 cm volume did: approach 55 deg past vertical)."""
    from synthetic_depth import Sphere, camera_on_sphere, render_depth, table_scene
    T = camera_on_sphere((0, 0, radius), 0.8, 35.0, 200.0)
    depth = render_depth([table_scene(), Sphere((0, 0, radius), radius)], INTRINSICS, T,
                         np.random.default_rng(3))
    pg = PIPE.detect(depth, INTRINSICS, T).by_strategy("sphere")[0]
    toward = -T[:2, 3] / np.linalg.norm(T[:2, 3])  # horizontal camera -> ball
    assert pg.approach[:2] @ toward > -0.2, pg.approach  # not coming back from the far side
    assert pg.approach[2] < -0.5  # descending onto the ball
    reach = PIPE.config.refine.volume_z_max
    assert reach < pg.region.offset + 2 * radius  # the cap is what acts here


@pytest.mark.parametrize("distance", [0.55, 0.95])
def test_fully_seen_ball_is_not_discounted_for_its_eaten_rim(distance):
    """A whole ball in view loses about half a normal window along its silhouette to the
    curvature test; its visibility must still count as full (near and far alike), or a far
    ball loses to any box (the tripod foot beat a tennis ball that way)."""
    depth, T, truth = frame("ball", distance, 45.0, 30.0, seed=11)
    best = PIPE.detect(depth, INTRINSICS, T).by_strategy("sphere")[0]
    vis_full = PIPE.config.ransac.visibility_full
    assert best.quality.visibility >= vis_full, best.quality
    # the disc's full image area would have discounted it
    r_px = truth.radius * np.sqrt(INTRINSICS.fx * INTRINSICS.fy) / np.linalg.norm(
        truth.center - T[:3, 3])
    assert best.quality.n_pixels / (np.pi * r_px**2) < vis_full


def test_detection_is_deterministic_for_a_seed():
    depth, T, _ = frame("box", 0.8, 45.0, 10.0, seed=9)
    a = PIPE.detect(depth, INTRINSICS, T, rng=np.random.default_rng(5))
    b = PIPE.detect(depth, INTRINSICS, T, rng=np.random.default_rng(5))
    assert len(a.pregrasps) == len(b.pregrasps) > 0
    for p, q in zip(a.pregrasps, b.pregrasps, strict=True):
        assert p.strategy == q.strategy and p.score == q.score
        assert np.array_equal(p.pose, q.pose)


def test_timings_cover_every_stage():
    depth, T, _ = frame("ball", 0.7, 45.0, 0.0)
    det = PIPE.detect(depth, INTRINSICS, T)
    assert {"normals", "segmentation", "fitting", "pregrasps", "refinement", "accessibility",
            "total"} <= set(det.timings_ms)
    assert all(v >= 0 for v in det.timings_ms.values())


def test_success_rate_over_many_viewpoints():
    """All checks on 90 views (5 objects x 3 distances x 3 elevations x 2 azimuths).

    Known misses (docs/perception.md): the 1.6 cm thin disk at 0.95 m merges with the table
    from some directions, and an upright can's cap can outscore its side from high views.
    """
    passed = total = 0
    for name, kind in KIND.items():
        for dist in (0.55, 0.75, 0.95):
            for el in (35.0, 50.0, 65.0):
                for az in (20.0, 110.0):
                    depth, T, truth = frame(name, dist, el, az, seed=int(dist * 100 + el + az))
                    det = PIPE.detect(depth, INTRINSICS, T)
                    mine = det.by_strategy(kind)
                    ok = bool(mine) and all(matches(mine[0].primitive, truth).values())
                    if name != "upright":
                        ok = ok and det.pregrasps[0].strategy == kind
                    passed += ok
                    total += 1
    assert passed >= 0.9 * total, f"{passed}/{total}"


def test_strips_of_table_cut_off_by_dropouts_are_not_boxes():
    from synthetic_depth import Sphere, camera_on_sphere, render_depth, table_scene
    T = camera_on_sphere((0, 0, 0.04), 0.75, 45.0, 30.0)
    depth = render_depth([table_scene(), Sphere((0, 0, 0.04), 0.04)], INTRINSICS, T,
                         np.random.default_rng(3))
    for r0, c0 in ((150, 20), (160, 250)):  # dropout frames isolate ~10 x 6 cm patches of table
        depth[r0:r0 + 3, c0:c0 + 50] = 0.0
        depth[r0 + 27:r0 + 30, c0:c0 + 50] = 0.0
        depth[r0:r0 + 30, c0:c0 + 3] = 0.0
        depth[r0:r0 + 30, c0 + 47:c0 + 50] = 0.0

    def table_faces(cfg):
        det = PerceptionPipeline(cfg).detect(depth, INTRINSICS, T)
        return [p for p in det.pregrasps if p.strategy in ("box", "disk")
                and abs(p.primitive.center[2]) < 0.01], det

    faces, det = table_faces(PerceptionConfig())
    assert faces == [] and det.pregrasps[0].strategy == "sphere"
    # without a support plane (none may hold 100 % of the points) the strips are boxes
    no_support = replace(PerceptionConfig(), {"centroid": {"min_support_fraction": 1.0}})
    assert table_faces(no_support)[0]


def test_sphere_pregrasp_centres_the_ball_on_the_spherical_closing_centre():
    """Palm ``radius + standoff`` back along the approach and ``spherical_offset_x`` toward
    fingers 1/2 (hand +x) of the sphere's centre, wherever the refinement put it."""
    from shapegrasp_env.perception import Region

    depth, T, _ = frame("ball", 0.7, 50.0, 30.0, seed=6)
    cfg = PIPE.config.pregrasp
    assert cfg.spherical_offset_x == pytest.approx(0.014)
    for pg in PIPE.detect(depth, INTRINSICS, T).by_strategy("sphere"):
        rel = pg.pose[:3, :3].T @ (pg.position - pg.primitive.center)  # hand frame
        assert rel == pytest.approx([cfg.spherical_offset_x, 0.0,
                                     -(pg.primitive.radius + cfg.standoff)], abs=1e-6)
    # the offset turns with the hand anywhere in the region (pose and vectorized poses)
    region = Region("spherical", np.array([0.1, 0.2, 0.8]), np.eye(3), 0.05,
                    ((-1.0, 1.0), (-1.0, 1.0)), x_offset=0.014)
    for q in ((0.0, 0.0), (0.3, -0.2)):
        pose = region.pose(np.array(q))
        rel = pose[:3, :3].T @ (pose[:3, 3] - region.origin)
        assert rel == pytest.approx([0.014, 0.0, -0.05], abs=1e-12)
        assert np.allclose(region.poses(np.array([q]))[0], pose)
    centred = replace(PIPE.config, {"pregrasp": {"spherical_offset_x": 0.0}})
    plain = PerceptionPipeline(centred).detect(depth, INTRINSICS, T).by_strategy("sphere")[0]
    assert ray_miss(plain.primitive.center, plain.position, plain.approach) < 1e-6


def test_world_frame_regions_reproduce_the_world_poses():
    """detect() returns regions in the world frame: at the pre-grasp's region coordinates they
    give back its pose (the sphere's closing-centre offset included)."""
    depth, T, _ = frame("ball", 0.7, 50.0, 30.0, seed=6)
    pgs = [p for p in PIPE.detect(depth, INTRINSICS, T).pregrasps if p.region is not None]
    assert any(p.strategy == "sphere" for p in pgs)
    for pg in pgs:
        coords = np.asarray(pg.region_coords) if pg.region_coords else np.zeros(1)
        np.testing.assert_allclose(pg.region.pose(coords), pg.pose, atol=1e-9)
