"""``scripts/perceive.py`` on frames of the project's own wrist sensor, saved as a user's
sensor would save them (16-bit PNG in millimetres, ``.npy`` in metres, a pose text file)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from PIL import Image

import shapegrasp_env  # noqa: F401  (registers the environments)
from shapegrasp_env.perception.io import parse_intrinsics, read_depth, read_pose
from shapegrasp_env.perception.perceive_cli import main

ROOT = Path(__file__).resolve().parents[1]
# true radii of the named objects (shapegrasp_env/sim/objects.py)
SODA_CAN_RADIUS = 0.033
SOFTBALL_RADIUS = 0.0485
RADIUS_TOL = 0.003  # m: RANSAC on one noisy 320x240 frame at ~1 m


def _save_frame(folder: Path, name: str, seed: int) -> dict[str, str]:
    """One seeded table observation of ``name``: PNG (mm), .npy (m), pose and intrinsics."""
    env = gym.make("ShapeGrasp-Table-v0", fast=True)
    try:
        obs, _ = env.reset(seed=seed, options={"object": name, "placement": "upright"})
        frame = env.unwrapped._frame  # the observation's intrinsics and world_T_camera
    finally:
        env.close()
    depth = obs["depth"]
    folder.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.round(depth * 1000.0).astype(np.uint16)).save(folder / "depth.png")
    np.save(folder / "depth.npy", depth)
    np.savetxt(folder / "pose.txt", frame.world_T_camera)
    k = frame.intrinsics
    return {"png": str(folder / "depth.png"), "npy": str(folder / "depth.npy"),
            "pose": str(folder / "pose.txt"), "intrinsics": f"{k.fx},{k.fy},{k.cx},{k.cy}",
            "folder": str(folder)}


@pytest.fixture(scope="module")
def soda_can(tmp_path_factory) -> dict[str, str]:
    return _save_frame(tmp_path_factory.mktemp("soda_can"), "soda_can", seed=0)


def _run(frame: dict[str, str], depth_key: str, out: str, pose: bool = True,
         overlay: bool = False) -> dict:
    argv = ["--depth", frame[depth_key], "--intrinsics", frame["intrinsics"], "--out", out]
    argv += ["--pose", frame["pose"]] if pose else []
    argv += [] if overlay else ["--no-overlay"]
    assert main(argv) == 0
    return json.loads((Path(out) / "pregrasps.json").read_text())


def _best(record: dict, strategy: str) -> dict:
    found = [p for p in record["pregrasps"] if p["strategy"] == strategy]
    assert found, [p["strategy"] for p in record["pregrasps"]]
    return found[0]


def test_png_frame_of_a_soda_can_gives_its_cylinder(soda_can, tmp_path):
    record = _run(soda_can, "png", str(tmp_path / "out"), overlay=True)
    best = record["pregrasps"][0]
    assert best["strategy"] == "cylinder" and best["preshape"] == "cylindrical"
    assert set(best) >= {"strategy", "score", "preshape", "pose", "primitive"}
    cyl = best["primitive"]
    assert cyl["kind"] == "cylinder"
    assert abs(cyl["radius"] - SODA_CAN_RADIUS) < RADIUS_TOL, cyl
    # world frame from --pose: the standing can's axis is vertical and its centre is above the
    # table top (z = 0.40 m in the scene), within the can's 12.2 cm height
    assert abs(abs(cyl["axis"][2]) - 1.0) < 0.02, cyl
    assert 0.40 < cyl["center"][2] < 0.40 + 0.122, cyl
    pose = np.asarray(best["pose"])
    assert pose.shape == (4, 4) and np.allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3),
                                                atol=1e-4)
    assert record["inputs"]["width"] == 320 and record["inputs"]["depth_scale"] == 0.001
    # the overlay: the depth image with the cylinder's outline drawn in the cylinder colour
    img = np.asarray(Image.open(tmp_path / "out" / "overlay.png").convert("RGB")).astype(int)
    red = (abs(img[..., 0] - 214) < 20) & (abs(img[..., 1] - 39) < 20) & (abs(img[..., 2] - 40)
                                                                          < 20)
    assert img.shape[1] > 400 and red.sum() > 100


def test_npy_in_metres_gives_the_png_detections_within_the_mm_quantization(soda_can, tmp_path):
    png = _run(soda_can, "png", str(tmp_path / "png"))
    npy = _run(soda_can, "npy", str(tmp_path / "npy"))
    assert npy["inputs"]["depth_scale"] == 1.0
    a, b = _best(png, "cylinder"), _best(npy, "cylinder")
    assert abs(a["primitive"]["radius"] - b["primitive"]["radius"]) < 0.002
    assert np.linalg.norm(np.subtract(a["pose"], b["pose"])[:3, 3]) < 0.005
    assert [p["strategy"] for p in png["pregrasps"]][:2] == [
        p["strategy"] for p in npy["pregrasps"]][:2]
    # the .npy of the PNG's own millimetres reads as the same depth image, to the bit
    mm = np.asarray(Image.open(soda_can["png"])).astype(np.float64) * 0.001
    np.save(tmp_path / "mm.npy", mm)
    assert np.array_equal(read_depth(tmp_path / "mm.npy"), read_depth(soda_can["png"]))


def test_pose_file_maps_the_camera_frame_detections_to_the_world(soda_can, tmp_path):
    world = _run(soda_can, "png", str(tmp_path / "world"))
    camera = _run(soda_can, "png", str(tmp_path / "camera"), pose=False)
    T = np.loadtxt(soda_can["pose"])
    assert len(world["pregrasps"]) == len(camera["pregrasps"]) > 0
    cam_cyl = _best(camera, "cylinder")
    # identity pose: the camera frame (z forward) is the world: the can stands ~1 m ahead
    assert 0.5 < cam_cyl["primitive"]["center"][2] < 2.0
    for pw, pc in zip(world["pregrasps"], camera["pregrasps"], strict=True):
        if pw["strategy"] in ("cylinder", "box"):  # not levelled by world up: same pose
            assert np.allclose(T @ np.asarray(pc["pose"]), pw["pose"], atol=1e-4)
        assert np.allclose(T[:3, :3] @ pc["primitive"]["center"] + T[:3, 3],
                           pw["primitive"]["center"], atol=1e-4)


def test_png_frame_of_a_ball_gives_its_sphere(tmp_path):
    frame = _save_frame(tmp_path / "ball", "softball", seed=0)
    sphere = _best(_run(frame, "png", str(tmp_path / "out")), "sphere")
    assert abs(sphere["primitive"]["radius"] - SOFTBALL_RADIUS) < RADIUS_TOL, sphere


def _bad_inputs(folder: Path) -> None:
    Image.fromarray(np.zeros((240, 320), np.uint8)).save(folder / "grey8.png")
    Image.fromarray(np.zeros((240, 320, 3), np.uint8)).save(folder / "rgb.png")
    np.save(folder / "rgb.npy", np.zeros((240, 320, 3)))
    (folder / "junk.png").write_text("not a png")
    (folder / "pose_3x3.txt").write_text("1 0 0\n0 1 0\n0 0 1\n")
    (folder / "pose_scaled.txt").write_text("2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n")


@pytest.mark.parametrize("depth, intrinsics, pose, message", [
    ("missing.png", "290,290,159.5,119.5", None, "depth file not found"),
    ("grey8.png", "290,290,159.5,119.5", None, "16-bit"),
    ("rgb.png", "290,290,159.5,119.5", None, "16-bit"),
    ("junk.png", "290,290,159.5,119.5", None, "not a readable PNG"),
    ("rgb.npy", "290,290,159.5,119.5", None, "must be (H, W)"),
    ("pose_3x3.txt", "290,290,159.5,119.5", None, "unsupported depth file type"),
    ("SODA", "290,290,159.5", None, "four numbers fx,fy,cx,cy"),
    ("SODA", "290,290,x,119.5", None, "four numbers fx,fy,cx,cy"),
    ("SODA", "159.5,119.5,290,290", None, "principal point"),
    ("SODA", "-290,290,159.5,119.5", None, "positive"),
    ("SODA", "290,290,159.5,119.5", "pose_3x3.txt", "4x4"),
    ("SODA", "290,290,159.5,119.5", "pose_scaled.txt", "not a rotation"),
    ("SODA", "290,290,159.5,119.5", "missing.txt", "pose file not found"),
])
def test_bad_input_is_a_one_line_error(soda_can, tmp_path, capsys, depth, intrinsics, pose,
                                       message):
    _bad_inputs(tmp_path)
    argv = ["--depth", soda_can["png"] if depth == "SODA" else str(tmp_path / depth),
            f"--intrinsics={intrinsics}", "--out", str(tmp_path / "out")]
    argv += ["--pose", str(tmp_path / pose)] if pose else []
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("perceive.py: error:") and message in err, err
    assert err.count("\n") == 1
    assert not (tmp_path / "out" / "pregrasps.json").exists()


def test_script_reports_bad_file_without_traceback(tmp_path):
    Image.fromarray(np.zeros((240, 320, 3), np.uint8)).save(tmp_path / "rgb.png")
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "perceive.py"), "--depth",
         str(tmp_path / "rgb.png"), "--intrinsics", "290,290,159.5,119.5", "--out",
         str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
    assert "16-bit" in proc.stderr


def test_readers_accept_the_common_variants(tmp_path):
    """A pose as one line of 16 numbers, NaN as no reading, a depth scale for 0.1 mm PNGs."""
    T = np.eye(4)
    T[:3, 3] = (0.1, 0.2, 0.3)
    (tmp_path / "pose.txt").write_text(" ".join(str(v) for v in T.ravel()) + "\n")
    assert np.array_equal(read_pose(tmp_path / "pose.txt"), T)
    depth = np.full((20, 30), 1.25)
    depth[0, 0] = np.nan
    np.save(tmp_path / "d.npy", depth)
    read = read_depth(tmp_path / "d.npy")
    assert read.dtype == np.float32 and read[0, 0] == 0.0 and read[1, 1] == np.float32(1.25)
    Image.fromarray(np.full((20, 30), 12500, np.uint16)).save(tmp_path / "d.png")
    assert np.allclose(read_depth(tmp_path / "d.png", depth_scale=1e-4), 1.25)
    k = parse_intrinsics("290, 291, 14.5, 9.5", 30, 20)
    assert (k.fx, k.fy, k.cx, k.cy, k.width, k.height) == (290, 291, 14.5, 9.5, 30, 20)


def test_perceive_modules_import_neither_sim_nor_envs():
    code = ("import sys, shapegrasp_env.perception.perceive_cli, shapegrasp_env.perception.overlay;"
            " bad = [m for m in sys.modules if m.startswith(('shapegrasp_env.sim', "
            "'shapegrasp_env.envs', 'mujoco'))]; print(bad); sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
