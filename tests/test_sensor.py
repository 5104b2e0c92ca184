"""The ray-cast Xtion: geometry, noise statistics, range limits, dropouts, seeding."""

from __future__ import annotations

import contextlib
import math

import mujoco
import numpy as np
import pytest

from shapegrasp_env.sim import noise
from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec, add_object
from shapegrasp_env.sim.sensor import DepthSensor, SensorConfig
from shapegrasp_env.sim.viewpoints import look_at


def make_scene(objects=(), plane_z: float = 0.0, plane_normal_euler=(0.0, 0.0, 0.0), boxes=()):
    """A plane, static boxes [(half sizes, pos, euler)] and free objects [(ObjectSpec, pos,
    quat)], compiled and forwarded."""
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[5, 5, 0.1],
        pos=[0, 0, plane_z],
        euler=list(plane_normal_euler),
    )
    for size, pos, euler in boxes:
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=size, pos=pos, euler=euler)
    for i, (obj, pos, quat) in enumerate(objects):
        add_object(spec, obj, pos, quat, body_name=f"obj{i}")
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def obj(name: str, *geoms: GeomSpec, mass: float = 0.2) -> ObjectSpec:
    return ObjectSpec(name=name, geoms=tuple(geoms), mass=mass)


def down_pose(height: float) -> np.ndarray:
    """Camera ``height`` above the origin looking straight down."""
    return look_at([0, 0, height], [0, 0, 0], up=(1, 0, 0))


def test_plane_at_known_distance_mean_and_noise_std() -> None:
    model, data = make_scene()
    sensor = DepthSensor(model, SensorConfig(), camera=None)
    frame = sensor.capture(data, np.random.default_rng(1), world_T_camera=down_pose(1.0))
    d = frame.depth
    assert d.dtype == np.float32 and d.shape == (240, 320)
    valid = d > 0
    assert valid.mean() > 0.99  # fronto-parallel plane at 1 m: everything returns
    assert abs(float(d[valid].mean()) - 1.0) < 0.002
    # The model's std at each pixel (incidence grows towards the image corners).
    ideal = sensor.render_ideal(data, frame.world_T_camera)
    np.testing.assert_allclose(ideal.depth, 1.0, atol=1e-6)  # z-depth, not range along the ray
    theta = np.arccos(ideal.cos_incidence[valid])
    cfg = sensor.config
    expected = noise.expected_std(
        cfg.noise_params, 1.0, theta, sensor.intrinsics.fx, cfg.width, cfg.baseline_m
    )
    measured = float(np.std(d[valid] - ideal.depth[valid]))
    assert abs(measured / float(np.sqrt(np.mean(expected**2))) - 1.0) < 0.3
    # The noise grows with distance as the model says (sigma at 2 m ~ 3x sigma at 1 m).
    far = sensor.capture(data, np.random.default_rng(2), world_T_camera=down_pose(2.0)).depth
    std_far = float(np.std(far[far > 0]))
    expected_far = float(
        noise.expected_std(cfg.noise_params, 2.0, 0.0, sensor.intrinsics.fx, 320, 0.075)
    )
    assert abs(std_far / expected_far - 1.0) < 0.3
    assert std_far > 2.0 * measured


def test_nothing_below_min_range_nor_beyond_max_range() -> None:
    model, data = make_scene()
    sensor = DepthSensor(model, SensorConfig(min_range=0.5, max_range=3.5), camera=None)
    rng = np.random.default_rng(0)
    assert not sensor.capture(data, rng, world_T_camera=down_pose(0.45)).depth.any()
    near = sensor.capture(data, rng, world_T_camera=down_pose(0.52)).depth
    assert (near > 0).mean() > 0.5
    assert near[near > 0].min() >= 0.5
    assert not sensor.capture(data, rng, world_T_camera=down_pose(3.8)).depth.any()


def test_dropouts_at_grazing_angles() -> None:
    """Camera 0.3 m over a floor, looking down 17 deg: rows near the horizon are seen grazing."""
    model, data = make_scene()
    sensor = DepthSensor(model, SensorConfig(max_range=10.0), camera=None)
    pose = look_at([0, 0, 0.3], [1.0, 0, 0.0])
    ideal = sensor.render_ideal(data, pose)
    depth = sensor.capture(data, np.random.default_rng(0), world_T_camera=pose).depth
    theta = np.degrees(np.arccos(ideal.cos_incidence))
    seen = (ideal.depth > 0.6) & (ideal.depth < 9.0)
    grazing = seen & (theta > 86.0)
    steep = seen & (theta < 65.0)
    assert grazing.sum() > 500 and steep.sum() > 500
    assert (depth[grazing] > 0).mean() < 0.01
    assert (depth[steep] > 0).mean() > 0.98
    ramp = seen & (theta > 76.0) & (theta < 79.0)  # dropout probability ~0.4-0.6 there
    assert 0.2 < (depth[ramp] > 0).mean() < 0.8


def test_projector_shadow_beside_a_depth_edge() -> None:
    """A box 0.3 m above the floor shadows the floor beside it, away from the projector."""
    box = obj("box", GeomSpec("box", (0.1, 0.1, 0.02)))
    model, data = make_scene([(box, (0, 0, 0.3), (1, 0, 0, 0))])
    cfg = SensorConfig(noise_params=noise.NoiseParams(lateral_sigma_px=0.0, lateral_angle_px=0.0))
    sensor = DepthSensor(model, cfg, camera=None)
    pose = look_at([0, 0, 1.0], [0, 0, 0], up=(1, 0, 0))
    ideal = sensor.render_ideal(data, pose).depth
    depth = sensor.capture(data, np.random.default_rng(0), world_T_camera=pose).depth
    row = 120
    top = np.flatnonzero(np.abs(ideal[row] - 0.68) < 1e-3)  # the box's top face
    left, right = top.min(), top.max()
    f, b = sensor.intrinsics.fx, cfg.baseline_m
    width = f * b * (1 / 0.68 - 1 / 1.0)  # shadow width in px (projector to the right, +x)
    missing_left = np.flatnonzero(depth[row, :left] == 0)
    assert abs(len(missing_left) - width) <= 2.0
    assert missing_left.min() >= left - width - 2  # contiguous band next to the edge
    assert (depth[row, right + 1 : right + 30] > 0).all()  # no shadow on the projector side


def test_frames_are_geometrically_consistent() -> None:
    """Back-projected pixels of a sphere land on the sphere's surface, in world coordinates."""
    ball = obj("ball", GeomSpec("sphere", (0.06,)))
    centre = np.array([0.3, -0.1, 0.06])
    model, data = make_scene([(ball, centre, (1, 0, 0, 0))])
    sensor = DepthSensor(model, SensorConfig(noise=False), camera=None)
    pose = look_at([0.9, 0.3, 0.6], centre)
    frame = sensor.capture(data, np.random.default_rng(0), world_T_camera=pose)
    ideal = sensor.render_ideal(data, pose)
    on_ball = ideal.geom_id == mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "obj0/g0")
    assert on_ball.sum() > 300
    k = frame.intrinsics
    rays = k.pixel_rays()[on_ball]
    pts_cam = rays * frame.depth[on_ball][:, None]
    pts = pts_cam @ frame.world_T_camera[:3, :3].T + frame.world_T_camera[:3, 3]
    np.testing.assert_allclose(np.linalg.norm(pts - centre, axis=1), 0.06, atol=1e-5)
    # The centre projects near the middle of the image since the camera looks at it.
    v, u = np.argwhere(on_ball).mean(axis=0)
    assert abs(u - k.cx) < 3 and abs(v - k.cy) < 3


def test_mujoco_camera_pose_is_used_by_default() -> None:
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1])
    body = spec.worldbody.add_body(name="wrist", pos=[0, 0, 0.8])
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.03, 0.03, 0.03]
    )  # housing around the camera
    body.add_camera(name="wrist_depth")  # MuJoCo camera looks along -z: straight down
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    frame = DepthSensor(model, SensorConfig(noise=False)).capture(data, np.random.default_rng(0))
    np.testing.assert_allclose(frame.world_T_camera[:3, 2], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(frame.depth, 0.8, atol=1e-6)  # the housing is not in the image
    with pytest.raises(ValueError, match="no camera named"):
        DepthSensor(model, camera="nope")


def test_same_seed_same_image_different_seeds_differ_only_by_noise() -> None:
    box = obj("box", GeomSpec("box", (0.05, 0.08, 0.04)))
    can = obj("can", GeomSpec("cylinder", (0.033, 0.06)))
    model, data = make_scene(
        [(box, (0.0, 0.0, 0.04), (0.92, 0, 0, 0.39)), (can, (0.12, -0.1, 0.06), (1, 0, 0, 0))]
    )
    sensor = DepthSensor(model, camera=None)
    pose = look_at([0.6, 0.2, 0.6], [0.05, -0.05, 0.03])
    a = sensor.capture(data, np.random.default_rng(7), world_T_camera=pose).depth
    b = sensor.capture(data, np.random.default_rng(7), world_T_camera=pose).depth
    c = sensor.capture(data, np.random.default_rng(8), world_T_camera=pose).depth
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    ideal = sensor.render_ideal(data, pose)
    edges = noise.edge_band(ideal.depth, 0.02)
    edges = np.convolve(edges.ravel().astype(float), np.ones(5), "same").reshape(edges.shape) > 0
    theta = np.degrees(np.arccos(ideal.cos_incidence))
    stable = ~edges & (theta < 65)
    both = stable & (a > 0) & (c > 0)
    assert both.sum() > 0.9 * (stable & (ideal.depth > 0)).sum() - 1  # same pixels return
    z = ideal.depth[both]
    sigma = noise.expected_std(
        sensor.config.noise_params, z, np.radians(theta[both]), sensor.intrinsics.fx, 320, 0.075
    )
    assert np.all(
        np.abs(a[both] - c[both]) < 6 * sigma + 0.01 * z**2
    )  # within noise + one quant step
    assert np.all(np.abs(a[both] - z) < 5 * sigma + 0.01 * z**2)


@pytest.mark.parametrize("stride", [2, 4])
def test_coarse_to_fine_equals_casting_every_pixel(stride: int) -> None:
    """Interpolating planar faces must not change the image, thin and small geoms included."""
    rod = obj("rod", GeomSpec("cylinder", (0.002, 0.15)))  # ~1 px wide at 0.9 m
    bead = obj("bead", GeomSpec("sphere", (0.003,)))
    box = obj("box", GeomSpec("box", (0.05, 0.07, 0.03)))
    tet = obj(
        "tet",
        GeomSpec("mesh", vertices=np.array([[0, 0, 0], [0.06, 0, 0], [0, 0.06, 0], [0, 0, 0.06]])),
    )
    table = ([0.25, 0.3, 0.02], [0.0, 0.0, -0.02], [0, 0, 0.3])  # static boxes, analytic path
    leg = ([0.015, 0.015, 0.2], [0.2, -0.25, -0.2], [0.1, 0.2, 0.0])
    bar = ([0.004, 0.3, 0.004], [-0.2, 0.0, 0.01], [0.0, 0.0, 0.7])  # thin static box
    model, data = make_scene(
        plane_z=-0.4,
        boxes=(table, leg, bar),
        objects=[
            (rod, (0.0, 0.1, 0.05), (0.707, 0.707, 0, 0)),
            (bead, (-0.05, -0.05, 0.003), (1, 0, 0, 0)),
            (box, (0.1, -0.1, 0.03), (0.95, 0.1, 0.2, 0.2)),
            (tet, (-0.12, 0.05, 0.0), (1, 0, 0, 0)),
        ],
    )
    pose = look_at([0.5, 0.5, 0.7], [0, 0, 0])
    full = DepthSensor(model, SensorConfig(coarse_stride=1), camera=None).render_ideal(data, pose)
    fast = DepthSensor(model, SensorConfig(coarse_stride=stride), camera=None).render_ideal(
        data, pose
    )
    assert fast.rays_cast < 0.6 * full.rays_cast
    for i, name in enumerate(("rod", "bead", "box", "tet")):  # every object is in the image
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"obj{i}/g0")
        assert (full.geom_id == gid).sum() > 0, name
    np.testing.assert_array_equal(fast.geom_id, full.geom_id)
    np.testing.assert_allclose(fast.depth, full.depth, atol=2e-6)  # float32 interpolation
    np.testing.assert_allclose(fast.cos_incidence, full.cos_incidence, atol=1e-5)


def test_bad_configs_are_rejected() -> None:
    with pytest.raises(ValueError, match="min_range"):
        SensorConfig(min_range=2.0, max_range=1.0)
    with pytest.raises(ValueError, match="coarse_stride"):
        SensorConfig(coarse_stride=0)
    with pytest.raises(ValueError, match="grazing"):
        noise.NoiseParams(grazing_start_deg=80, grazing_full_deg=70)
    model, data = make_scene()
    sensor = DepthSensor(model, camera=None)
    with pytest.raises(ValueError, match="pass world_T_camera"):
        sensor.capture(data, np.random.default_rng(0))
    with pytest.raises(ValueError, match="rotation"):
        sensor.capture(data, np.random.default_rng(0), world_T_camera=np.diag([1.0, 1.0, 2.0, 1.0]))


def test_any_size_and_intrinsics_from_the_fov() -> None:
    cfg = SensorConfig(width=160, height=120)
    k = cfg.intrinsics()
    assert (k.width, k.height) == (160, 120)
    assert k.fx == pytest.approx(80 / math.tan(math.radians(29)))
    model, data = make_scene()
    frame = DepthSensor(model, cfg, camera=None).capture(
        data, np.random.default_rng(0), down_pose(1.0)
    )
    assert frame.depth.shape == (120, 160)


def test_yaml_preset_holds_the_defaults() -> None:
    from pathlib import Path

    from shapegrasp_env.config import ConfigError, from_mapping, from_yaml

    preset = Path(__file__).resolve().parent.parent / "configs" / "sensor.yaml"
    assert from_yaml(SensorConfig, preset) == SensorConfig()
    with pytest.raises(ConfigError, match="noise_params.sigma_bse_m"):
        from_mapping(SensorConfig, {"noise_params": {"sigma_bse_m": 0.001}})


def _cast_in_scene(model, data, sensor: DepthSensor, pose: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Bare ``mj_multiRay`` of the sensor's pixel rays on the scene's own model: the geom id
    and the range (0 = none or beyond the 3 m max range) of every pixel, as images."""
    rays = sensor.intrinsics.pixel_rays().reshape(-1, 3) @ pose[:3, :3].T
    n = rays.shape[0]
    gid, dist = np.zeros(n, dtype=np.int32), np.zeros(n)
    mujoco.mj_multiRay(
        model, data, pose[:3, 3].copy(), rays.ravel(), None, 1, -1, gid, dist, None, n, 10.0
    )
    shape = (sensor.intrinsics.height, sensor.intrinsics.width)
    ref = np.where((dist > 0) & (dist <= 3.0), dist, 0.0).reshape(shape)
    return gid.reshape(shape), ref


def test_private_ray_model_matches_casting_in_the_scene_model() -> None:
    """The sensor's own ray model (moved meshes, frustum culling, mesh silhouettes) gives what
    ``mj_multiRay`` on the scene's model gives, pixel for pixel."""
    from shapegrasp_env.sim.generator import generate_objects

    objs = [(o, (0.12 * i - 0.15, 0.05 * (i % 2), 0.08), (0.9, 0.1, 0.3, 0.3)) for i, o in
            enumerate(generate_objects(3, seed=2))]  # fmt: skip
    ring = obj("ring", GeomSpec("cylinder", (0.05, 0.01), quat=(0.8, 0.6, 0, 0)))
    objs.append((ring, (0.1, -0.15, 0.05), (1, 0, 0, 0)))
    model, data = make_scene(objs, boxes=[([0.3, 0.3, 0.02], [0, 0, -0.02], [0, 0, 0])])
    pose = look_at([0.35, -0.3, 0.6], [0, 0, 0.02])
    sensor = DepthSensor(model, SensorConfig(coarse_stride=1, max_range=3.0), camera=None)
    mine = sensor.render_ideal(data, pose)
    gid, ref = _cast_in_scene(model, data, sensor, pose)
    meshes = np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_MESH)
    assert np.isin(mine.geom_id, meshes).sum() > 2000  # the meshes are in view
    np.testing.assert_array_equal(mine.geom_id, np.where(ref > 0, gid, -1))
    np.testing.assert_allclose(mine.depth, ref, atol=2e-6)


def _sphere_mesh(n_vertices: int, radii=(0.04, 0.04, 0.06)) -> tuple[np.ndarray, np.ndarray]:
    """A convex ellipsoid mesh: a Fibonacci lattice of vertices and its hull's triangles."""
    from scipy.spatial import ConvexHull

    i = np.arange(n_vertices) + 0.5
    phi, theta = np.arccos(1 - 2 * i / n_vertices), np.pi * (1 + 5**0.5) * i
    v = np.c_[np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)] * radii
    return v, ConvexHull(v).simplices


def _brute_force_inradius(v: np.ndarray, f: np.ndarray) -> float:
    """The definition: convex iff no vertex is in front of any face plane (vertices x faces)."""
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    norm = np.linalg.norm(n, axis=1)
    f, n = f[norm > 1e-12], n[norm > 1e-12] / norm[norm > 1e-12, None]
    c = v.mean(axis=0)
    depth = np.einsum("ij,ij->i", n, v[f[:, 0]] - c)
    n, depth = n * np.sign(depth)[:, None], np.abs(depth)
    if ((v - c) @ n.T - depth).max() > 1e-6 * np.ptp(v, axis=0).max():
        return 0.0
    return float(depth.min())


def test_mesh_convexity_check_agrees_with_its_definition() -> None:
    """The hull-graph climb gives the brute-force answer: convex hulls, bumpy (non-convex)
    spheres, a box with coplanar grid points on its faces, a dented box."""
    from scipy.spatial import ConvexHull

    from shapegrasp_env.sim.raycast import HullGraph, mesh_shape

    rng = np.random.default_rng(0)
    meshes = []
    for k in range(12):
        pts = rng.normal(size=(int(rng.integers(8, 300)), 3)) * rng.random(3)
        meshes.append((pts, ConvexHull(pts).simplices))
        v, f = _sphere_mesh(200)
        meshes.append((v * (1 + 0.05 * rng.random((200, 1)) * (k % 2)), f))
    g = np.linspace(-1, 1, 6)
    box = np.array(
        [p for p in np.stack(np.meshgrid(g, g, g), -1).reshape(-1, 3) if abs(p).max() == 1]
    )
    faces = ConvexHull(box).simplices
    dented = box.copy()
    dented[np.flatnonzero((np.abs(box[:, :2]).max(1) < 0.5) & (box[:, 2] == 1))[0], 2] = 0.9
    meshes += [(box * 0.03, faces), (dented * 0.03, faces)]
    kinds = set()
    for v, f in meshes:
        want = _brute_force_inradius(v, f)
        got = mesh_shape(v, f, HullGraph.from_points(v)).inradius
        assert got == pytest.approx(want, abs=1e-12)
        kinds.add(want > 0)
    assert kinds == {True, False}  # both convex and non-convex meshes were checked


def test_sensor_setup_is_linear_in_the_mesh_size() -> None:
    """A 20k-triangle mesh object (issue 14): the sensor sets up in a fraction of a second and
    allocates < 60 MB (checking convexity with a vertices x faces table took 12 s and 3 GB),
    and still sees the mesh where it is."""
    import time
    import tracemalloc

    v, f = _sphere_mesh(10_002)
    assert len(f) >= 20_000
    model, data = make_scene([(obj("big", GeomSpec("mesh", vertices=v, faces=f)), (0, 0, 0.06),
                               (1, 0, 0, 0))])  # fmt: skip
    tracemalloc.start()
    t0 = time.process_time()
    sensor = DepthSensor(model, SensorConfig(noise=False), camera=None)
    cpu_s = time.process_time() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 60e6, f"{peak / 1e6:.0f} MB"
    assert cpu_s < 1.5  # ~0.1-0.3 s on the development machine
    ideal = sensor.render_ideal(data, down_pose(1.0))
    assert ideal.depth[120, 160] == pytest.approx(1.0 - 0.12, abs=1e-3)  # the mesh's top
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "obj0/g0")
    radius_px = sensor.intrinsics.fx * 0.04 / (1.0 - 0.12)  # its widest circle, seen from above
    assert (ideal.geom_id == gid).sum() == pytest.approx(np.pi * radius_px**2, rel=0.15)


@contextlib.contextmanager
def _jit(flag: str):
    """The sensor's compiled kernels on ("1") or off ("0") inside the block."""
    from shapegrasp_env.sim import sensor_jit

    before = sensor_jit.ENABLED
    sensor_jit.ENABLED = flag == "1" and sensor_jit.AVAILABLE
    try:
        yield
    finally:
        sensor_jit.ENABLED = before


def test_projector_shadow_and_edge_band_match_their_definitions() -> None:
    """Both code paths (numpy; numba kernels when installed) against the definitions: shadowed
    iff a pixel to the projector's side maps to a projector column at or beyond this one's;
    in the band iff a 4-neighbour's depth differs by more than the threshold."""
    from shapegrasp_env.sim import sensor_jit

    rng = np.random.default_rng(3)
    fb = np.float32(288.6 * 0.075)
    paths = ["0", "1"] if sensor_jit.AVAILABLE else ["0"]
    for k in range(60):
        h, w = int(rng.integers(2, 12)), int(rng.integers(2, 40))
        z = rng.choice(np.float32([0.0, 0.06, 0.4, 0.7, 1.0, 2.5]), (h, w))
        if k % 3 == 0:
            z = np.full((h, w), 0.9, np.float32)
            z[:, w // 3 : w // 2] = np.float32(rng.uniform(0.1, 0.8))
        for side in (1, -1):
            zs = z[:, ::-1] if side < 0 else z
            with np.errstate(divide="ignore"):
                proj = np.where(zs > 0, np.arange(w, dtype=np.float32) - fb / zs, np.inf)
            want = np.array(
                [[zs[v, u] > 0 and (proj[v, u + 1 :] <= proj[v, u]).any() for u in range(w)]
                 for v in range(h)]
            )  # fmt: skip
            want = want[:, ::-1] if side < 0 else want
            for jit in paths:
                with _jit(jit):
                    got = noise.projector_shadow(z, 288.6, 0.075, side)
                np.testing.assert_array_equal(got, want)
        pad = np.pad(z, 1, mode="edge")
        want = np.zeros((h, w), bool)
        for dv, du in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            want |= np.abs(pad[1 + dv : 1 + dv + h, 1 + du : 1 + du + w] - z) > np.float32(0.02)
        for jit in paths:
            with _jit(jit):
                np.testing.assert_array_equal(noise.edge_band(z, 0.02), want)


def test_compiled_kernels_give_the_numpy_frames() -> None:
    """With numba the per-pixel passes are compiled; the frames are bit-identical to numpy's
    (ideal depth, cosines and noisy depth, same seed), on a scene with every kind of pixel."""
    from shapegrasp_env.sim import sensor_jit

    # numba comes with the dev extra the test command installs: missing, the install is broken
    assert sensor_jit.AVAILABLE, "numba is not installed: pip install -e '.[dev]' (or '.[fast]')"
    box = obj("box", GeomSpec("box", (0.05, 0.07, 0.03)))
    ball = obj("ball", GeomSpec("sphere", (0.04,)))
    v, f = _sphere_mesh(300)
    model, data = make_scene(
        [(box, (0.1, -0.1, 0.03), (0.95, 0.1, 0.2, 0.2)), (ball, (-0.1, 0.05, 0.04), (1, 0, 0, 0)),
         (obj("mesh", GeomSpec("mesh", vertices=v, faces=f)), (0.05, 0.15, 0.06), (1, 0, 0, 0))],
    )  # fmt: skip
    sensor = DepthSensor(model, camera=None)
    frames = {}
    for jit in ("0", "1"):
        with _jit(jit):
            for i, pose in enumerate([look_at([0.6, 0.2, 0.6], [0, 0, 0]), down_pose(0.7)]):
                ideal = sensor.render_ideal(data, pose)
                noisy = sensor.capture(data, np.random.default_rng(i), world_T_camera=pose)
                frames[jit, i] = (ideal.depth, ideal.cos_incidence, ideal.geom_id, noisy.depth)
    for i in range(2):
        for a, b in zip(frames["0", i], frames["1", i], strict=True):
            np.testing.assert_array_equal(a, b)
    assert (frames["1", 0][3] == 0).mean() < 0.5 and (frames["1", 0][3] > 0).any()


def test_geoms_hidden_behind_a_box_leave_the_rays_group_and_change_nothing() -> None:
    """Table legs under a table top, seen from above, are culled (every ray to them meets the
    top first); a leg that shows past the top's edge is not; the image equals mj_multiRay on
    the scene's own model pixel for pixel."""
    top = ([0.3, 0.3, 0.02], [0, 0, -0.02], [0, 0, 0])
    legs = [([0.02, 0.02, 0.2], [x, y, -0.24], [0, 0, 0]) for x in (-0.2, 0.2) for y in (-0.2, 0.2)]
    outside = ([0.02, 0.02, 0.2], [0.45, 0.0, -0.24], [0, 0, 0])  # beside the top: visible
    ball = obj("ball", GeomSpec("sphere", (0.04,)))
    model, data = make_scene([(ball, (0.05, 0.0, 0.04), (1, 0, 0, 0))], plane_z=-0.45,
                             boxes=[top, *legs, outside])  # fmt: skip
    pose = look_at([0.3, -0.2, 0.9], [0.05, 0, 0])
    sensor = DepthSensor(model, SensorConfig(coarse_stride=1, max_range=3.0), camera=None)
    mine = sensor.render_ideal(data, pose)
    boxes = np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_BOX)  # top, 4 legs, outside
    group = sensor.rays._ray_model.geom_group[sensor.rays._ray_index[boxes]]
    np.testing.assert_array_equal(group, [0, 1, 1, 1, 1, 0])
    gid, ref = _cast_in_scene(model, data, sensor, pose)
    assert (gid == boxes[-1]).sum() > 100  # the leg beside the top is in the image
    np.testing.assert_array_equal(mine.geom_id, np.where(ref > 0, gid, -1))
    np.testing.assert_allclose(mine.depth, ref, atol=2e-6)


def _culling_both_ways(rays, data, pose):
    """``RayModel.view``'s culling compiled and in numpy on one pose: (FrameView, groups) of
    each; the compiled one is (None, None) where it defers to numpy."""
    R, p = pose[:3, :3], np.ascontiguousarray(pose[:3, 3])
    rays._sync(data)
    world, cam = rays._box_corners(data, p, R)
    out = []
    for jit in ("1", "0"):
        with _jit(jit):
            view = (rays._view_compiled if jit == "1" else rays._view_numpy)(data, p, R, world, cam)
        out += [view, None if view is None else rays._ray_model.geom_group.copy()]
    return out


def test_compiled_view_culling_gives_the_numpy_culling() -> None:
    """The compiled culling of ``RayModel.view`` (``sensor_jit.cull_view``, with the table-leg
    hiding and the mesh silhouettes) gives the numpy culling: the same thin rects, box corners,
    height-field and mesh masks and ray groups, from viewpoints seeing hidden legs, thin geoms,
    a mesh (also right at the lens) and a height field; where a decision is within rounding of
    its threshold (a geom 1 nm under a box face) it leaves the frame to the numpy code."""
    from shapegrasp_env.sim import sensor_jit

    assert sensor_jit.AVAILABLE, "numba is not installed: pip install -e '.[dev]' (or '.[fast]')"
    spec = mujoco.MjSpec()
    rng = np.random.default_rng(0)
    spec.add_hfield(name="hf", size=[0.2, 0.2, 0.05, 0.01], nrow=12, ncol=12,
                    userdata=list(rng.uniform(0, 1, 144)))  # fmt: skip
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="hf", pos=[0.7, 0, 0])
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1], pos=[0, 0, -0.45])
    box = mujoco.mjtGeom.mjGEOM_BOX
    spec.worldbody.add_geom(type=box, size=[0.3, 0.3, 0.02], pos=[0, 0, -0.02])  # the top
    for x, y in ((-0.2, -0.2), (-0.2, 0.2), (0.2, -0.2), (0.2, 0.2), (0.45, 0.0)):
        spec.worldbody.add_geom(type=box, size=[0.02, 0.02, 0.2], pos=[x, y, -0.24])
    v, f = _sphere_mesh(200)
    for i, (o, pos) in enumerate([
        (obj("mesh", GeomSpec("mesh", vertices=v, faces=f)), (0.0, 0.15, 0.07)),
        (obj("pin", GeomSpec("capsule", (0.004, 0.05))), (0.1, -0.1, 0.06)),
        (obj("block", GeomSpec("box", (0.04, 0.03, 0.02))), (-0.1, -0.1, 0.02)),
    ]):  # fmt: skip
        add_object(spec, o, pos, (0.9, 0.3, 0.2, 0.1), body_name=f"obj{i}")
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    sensor = DepthSensor(model, SensorConfig(coarse_stride=2), camera=None)
    rays = sensor.rays
    poses = [look_at([0.3, -0.2, 0.9], [0.05, 0, 0]), down_pose(0.8),
             look_at([0.0, 0.15 + 0.03, 0.07 + 0.03], [0, 0, 0]),  # at the mesh
             look_at([1.0, 0.3, 0.4], [0.5, 0, 0]), look_at([-0.6, 0.5, 0.1], [0, 0, -0.1])]
    for _ in range(60):
        eye = rng.normal(0, 0.5, 3) + [0, 0, 0.3]
        poses.append(look_at(eye, rng.normal(0, 0.2, 3), up=tuple(rng.normal(size=3))))
    seen = {"hidden": 0, "thin": 0, "mesh": 0, "slow": 0, "mesh at the lens": 0}
    legs = rays._ray_index[np.flatnonzero(model.geom_type == box)[1:5]]
    for pose in poses:
        mine, groups, ref, ref_groups = _culling_both_ways(rays, data, pose)
        assert mine is not None
        assert mine.thin_rects == ref.thin_rects
        np.testing.assert_array_equal(mine.box_corners, ref.box_corners)
        for a, b in ((mine.slow_mask, ref.slow_mask), (mine.mesh_mask, ref.mesh_mask)):
            assert (a is None) == (b is None)
            if a is not None:
                np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(groups, ref_groups)
        seen["hidden"] += bool((groups[legs] == 1).any() and pose[2, 3] > 0)
        seen["thin"] += bool(ref.thin_rects)
        seen["mesh"] += ref.mesh_mask is not None
        seen["slow"] += ref.slow_mask is not None
        seen["mesh at the lens"] += ref.mesh_mask is not None and bool(ref.mesh_mask.all())
    assert min(seen.values()) > 0, seen
    # a ball whose top is 1 nm under the face of a tilted box: hidden or not, left to numpy
    quat = np.array([0.98, 0.1, 0.15, 0.0]) / np.linalg.norm([0.98, 0.1, 0.15, 0.0])
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    normal, centre = rot.reshape(3, 3)[:, 2], np.array([0.1, 0.05, 0.3])
    spec.worldbody.add_geom(type=box, size=[0.1, 0.1, 0.02], pos=centre, quat=quat)
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.01, 0, 0], quat=quat,
                            pos=centre + normal * (0.02 - 0.01 - 1e-9))  # fmt: skip
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    rays = DepthSensor(model, SensorConfig(coarse_stride=2), camera=None).rays
    mine, _, ref, ref_groups = _culling_both_ways(rays, data, poses[1])
    assert mine is None
    with _jit("1"):
        view = rays.view(data, np.ascontiguousarray(poses[1][:3, 3]), poses[1][:3, :3])
    assert view.thin_rects == ref.thin_rects
    np.testing.assert_array_equal(view.box_corners, ref.box_corners)
    np.testing.assert_array_equal(rays._ray_model.geom_group, ref_groups)


def _noise_inputs(rng: np.random.Generator, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """Ideal depth and |cos| with every kind of pixel: blocks at several depths (edges,
    projector shadow), no hit, out of range, grazing incidence, cosines just above 1."""
    z = np.full((h, w), np.float32(rng.uniform(0.8, 1.6)))
    for _ in range(int(rng.integers(2, 8))):
        v0, u0 = int(rng.integers(0, h)), int(rng.integers(0, w))
        dv, du = int(rng.integers(1, h // 2 + 2)), int(rng.integers(1, w // 2 + 2))
        z[v0 : v0 + dv, u0 : u0 + du] = rng.choice([0.0, 0.1, 0.3, 0.5, 0.9, 3.9, 4.5])
    z += rng.normal(0, 0.002, (h, w)).astype(np.float32) * (z > 0)
    cos = rng.uniform(0.0, 1.0, (h, w)).astype(np.float32) ** 2  # many grazing pixels
    cos[rng.random((h, w)) < 0.02] = np.float32(1.0000001)
    return z.astype(np.float32), cos


def _draws_match(rng: np.random.Generator, seed: int, n_lateral: int, n: int) -> bool:
    """Whether ``rng`` is where a generator seeded ``seed`` is after float32 draws of
    ``n_lateral`` normals, ``n`` normals and some number (0..n) of uniforms, in that order."""
    replay = np.random.default_rng(seed)
    replay.standard_normal(n_lateral, dtype=np.float32)
    replay.standard_normal(n, dtype=np.float32)
    want = rng.bit_generator.state
    for _ in range(n + 1):
        if replay.bit_generator.state == want:
            return True
        replay.random(dtype=np.float32)
    return False


def test_compiled_noise_draws_what_the_numpy_noise_draws() -> None:
    """``DepthNoise.apply`` compiled (numba, drawing from the Generator inside the kernels)
    and in numpy: bit-identical frames, and the generator left in the same state after each
    of three frames in a row; both draw, in this order, 2 float32 normals per edge-band pixel,
    one per pixel, then float32 uniforms (one per kept pixel at grazing incidence)."""
    from shapegrasp_env.sim import sensor_jit

    assert sensor_jit.AVAILABLE, "numba is not installed: pip install -e '.[dev]' (or '.[fast]')"
    params = [
        noise.NoiseParams(),
        noise.NoiseParams(projector_side=-1, disparity_step_px=0.0),
        noise.NoiseParams(shadow=False, grazing_start_deg=40.0, grazing_full_deg=60.0),
    ]
    sizes = [(20, 320), (9, 643), (33, 333)]  # lateral sigma ~0.4-1.6 px; rows not 8k wide
    images = np.random.default_rng(11)
    for case in range(9):
        p, (h, w) = params[case % 3], sizes[case // 3]
        model = noise.DepthNoise(p, w, h, fx=0.9 * w, baseline_m=0.075, min_range=0.35,
                                 max_range=3.5)  # fmt: skip
        rngs = {jit: np.random.default_rng(case) for jit in ("0", "1")}
        for frame in range(3):
            z, cos = _noise_inputs(images, h, w)
            out = {}
            for jit, rng in rngs.items():
                before = rng.bit_generator.state
                with _jit(jit):
                    out[jit] = model.apply(z, cos, rng)
                if frame == 0:  # the draws themselves, counted from a fresh generator
                    zs = z.copy()
                    if p.shadow:
                        zs[noise.projector_shadow(z, model.fx, 0.075, p.projector_side)] = 0
                    n_lateral = 2 * int(noise.edge_band(zs, p.edge_threshold_m).sum())
                    assert n_lateral > 0
                    assert _draws_match(rng, case, n_lateral, h * w), (case, jit)
                assert rng.bit_generator.state != before
            np.testing.assert_array_equal(out["0"].view(np.uint32), out["1"].view(np.uint32))
            assert rngs["0"].bit_generator.state == rngs["1"].bit_generator.state
            assert ((out["1"] == 0) & (z > 0.4) & (z < 3.4)).any()  # dropouts, shadow


def test_compiled_dot_products_sum_as_numpys_einsum() -> None:
    """``write_cast`` and ``corner_planes`` take the normal . ray dot products themselves
    (``sensor_jit._dot3``): they must give the numpy path's images bit for bit, einsum's
    rounding included, on rows of every magnitude with zeros of both signs, infinities and
    NaN (whose sign the einsum's loops do not keep alike; the cosines take its absolute
    value)."""
    from shapegrasp_env.perception.camera import CameraIntrinsics
    from shapegrasp_env.sim import sensor_jit
    from shapegrasp_env.sim.coarse_grid import CoarseGrid

    assert sensor_jit.AVAILABLE, "numba is not installed: pip install -e '.[dev]' (or '.[fast]')"
    grid = CoarseGrid(CameraIntrinsics.from_fov(320, 240, 58.0, 45.0), 4, 3.5)
    rng = np.random.default_rng(3)
    special = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, 1e300])
    for n in (1, 3, 4941, 60_000):
        scale = 10.0 ** rng.uniform(-8, 8, (n, 1))
        normals, vec = rng.standard_normal((n, 3)) * scale, rng.standard_normal((n, 3))
        for a in (normals, vec):
            odd = rng.random((n, 3)) < 0.05
            a[odd] = rng.choice(special, odd.sum())
        dist = np.where(rng.random(n) < 0.2, -1.0, rng.uniform(0.01, 5.0, n))
        pix = rng.choice(grid.width * grid.height, n, replace=False)
        images = []
        for flag in ("0", "1"):
            depth = np.zeros(grid.width * grid.height, np.float32)
            cos = np.zeros_like(depth)
            with _jit(flag), np.errstate(over="ignore", invalid="ignore"):
                grid._write_cast(pix, dist, normals, vec, depth, cos)
                inv, plane = grid._corner_planes(dist, normals, vec)
            images.append([x.view(np.uint32).copy() for x in (depth, cos, inv, plane)])
        for numpy_image, compiled_image in zip(*images, strict=True):
            np.testing.assert_array_equal(compiled_image, numpy_image)
        finite = np.isfinite(normals).all(1) & np.isfinite(vec).all(1)
        dots = np.einsum("ij,ij->i", normals[finite], vec[finite])
        rows = min(int(finite.sum()), 2000)
        mine = np.array([sensor_jit._dot3(normals[finite], vec[finite], i) for i in range(rows)])
        np.testing.assert_array_equal(mine.view(np.uint64), dots[: mine.size].view(np.uint64))


def test_compiled_normal_draws_are_numpys() -> None:
    """``sensor_jit.standard_normals`` gives numpy's float32 ``standard_normal`` stream and
    leaves the generator where numpy leaves it, also from a half-used 64-bit draw; seed 5
    reaches, at draw 1,321,334, a wedge test that numba's own float32 normal decides the
    other way (it compares in float32, numpy in float64)."""
    from shapegrasp_env.sim import sensor_jit

    assert sensor_jit.AVAILABLE and sensor_jit.DRAWS, "numba (with its Generator support) missing"
    for seed, n, odd in ((5, 1_400_000, False), (0, 100_003, True), (1, 1, True), (2, 0, False)):
        want, got = np.random.default_rng(seed), np.random.default_rng(seed)
        if odd:  # the next 32-bit draw is the buffered half of a 64-bit one
            want.random(dtype=np.float32), got.random(dtype=np.float32)
        out = np.empty(n, np.float32)
        sensor_jit.standard_normals(got, out)
        ref = want.standard_normal(n, dtype=np.float32)
        np.testing.assert_array_equal(out.view(np.uint32), ref.view(np.uint32))
        assert got.bit_generator.state == want.bit_generator.state
        assert got.random() == want.random()


def test_noise_draws_through_numpy_when_the_compiled_draws_differ(monkeypatch) -> None:
    """If a numba or numpy release makes the compiled normals differ from numpy's stream,
    ``draws_match_numpy`` says so and ``DepthNoise`` runs the numpy code, not the kernels."""
    from shapegrasp_env.sim import sensor_jit

    assert sensor_jit.draws_match_numpy()

    def shifted(g, out):  # one draw off: what a changed algorithm would give
        g.standard_normal(dtype=np.float32)
        out[:] = g.standard_normal(out.size, dtype=np.float32)

    def kernel_called(*args):
        raise AssertionError("the compiled noise ran")

    model = noise.DepthNoise(noise.NoiseParams(), 64, 48, 60.0, 0.075, 0.5, 3.5)
    z = np.full((48, 64), 1.2, np.float32)
    z[10:30, 20:40] = 0.8
    cos = np.full((48, 64), 0.9, np.float32)
    monkeypatch.setattr(sensor_jit, "axial_noise", kernel_called)
    with pytest.raises(AssertionError, match="compiled noise ran"):
        model.apply(z, cos, np.random.default_rng(3))  # streams agree: the kernels run
    monkeypatch.setattr(sensor_jit, "standard_normals", shifted)
    sensor_jit.draws_match_numpy.cache_clear()
    try:
        assert not sensor_jit.draws_match_numpy()
        got = model.apply(z, cos, np.random.default_rng(3))
        monkeypatch.setattr(sensor_jit, "ENABLED", False)
        np.testing.assert_array_equal(got, model.apply(z, cos, np.random.default_rng(3)))
    finally:
        sensor_jit.draws_match_numpy.cache_clear()
