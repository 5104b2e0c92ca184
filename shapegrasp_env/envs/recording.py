"""Video of an episode: scene-camera frames at a fixed rate of simulated time.

``FrameRecorder`` is a step observer (``shapegrasp_env.sim.arm.StepObserver``): installed on a
scene, it renders a frame each time another ``1 / fps`` s of simulated time has passed, during
every arm motion (viewpoint moves, observation, the grasp trial). It reads the state only, so
an episode's physics is the same with and without it. The env uses it for
``render_mode="rgb_array_list"``; ``scripts/record_episode.py`` turns the frames into a video.

Also here: the pre-grasp marker drawn into MuJoCo's scene (user geoms, not part of the model:
neither physics nor the depth sensor see it), captions on frames (PIL) and the video writer
(imageio with its ffmpeg plugin, the optional ``video`` extra; GIFs through PIL).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from shapegrasp_env.sim import arm

Decorate = Callable[[mujoco.MjvScene], None]
"""Adds user geoms to a scene after ``update_scene`` and before ``render``."""

MARKER_RGBA = np.array([1.0, 0.85, 0.1, 0.9], dtype=np.float32)
"""Colour of the pre-grasp marker's approach arrow."""
PALM_RADIUS = 0.045
"""m: the translucent disk drawn at the pre-grasp (about the BH8-262's palm)."""
AXIS_LENGTH = 0.06
"""m: length of the hand frame's x (red) and y (green) axes at the pre-grasp."""
RECORDING_SHADOW_SIZE = 1024
"""px: shadow map of the recording renderer (the scenes' 4096 makes a frame ~5x slower on a
software OpenGL such as llvmpipe: 150-270 vs 30-60 ms at 160x120-640x480; it looks the same)."""
CAMERAS = ("overview", "side")
"""Scene cameras for rendering: the scene's fixed ``overview`` camera, or ``side``, closer and
from the side of the robot-to-object line, where the approaches (mostly outward from the
robot) are seen across (``side_camera``)."""


def side_camera() -> mujoco.MjvCamera:
    """A free camera 1.5 m from a point between the robot's shoulder and the object site,
    looking from the -y side and 25 deg down (the same for every scene)."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (0.42, 0.08, 0.62)
    cam.azimuth = 110.0
    cam.elevation = -25.0
    cam.distance = 1.5
    return cam


@dataclass(frozen=True)
class RecordedFrame:
    """One rendered frame: the image, when it shows the scene and what the protocol was doing."""

    image: np.ndarray
    """(H, W, 3) uint8."""
    sim_time: float
    """s of simulated time since the recorder was attached (the episode's start)."""
    phase: str


@dataclass(frozen=True)
class PregraspMarker:
    """The pre-grasp chosen for the running trial, as drawn in the frames."""

    world_T_hand: np.ndarray
    approach_offset: float
    """m: the intermediate pose's distance behind the pre-grasp (the arrow starts there)."""


class FrameRecorder:
    """Renders the scene every ``1 / fps`` s of simulated time while its scene is simulated.

    ``render(decorate)`` must return the current scene-camera image (``decorate`` adds the
    recorder's marker geoms to the MuJoCo scene before drawing).
    """

    def __init__(self, render: Callable[[Decorate], np.ndarray], fps: float) -> None:
        if not (fps > 0 and math.isfinite(fps)):
            raise ValueError(f"fps must be a positive number, got {fps}")
        self._render = render
        self.period = 1.0 / fps
        self.frames: list[RecordedFrame] = []
        self.current_phase = ""
        self.marker: PregraspMarker | None = None
        self._t0 = 0.0
        self._next = 0

    # ------------------------------------------------------------------ observer protocol
    def attach(self, scene) -> None:
        """Observe ``scene`` from now on (time zero of the frames) and take its first frame."""
        self.frames = []
        self.marker = None
        self.current_phase = ""
        self._t0 = float(scene.data.time)
        self._next = 0
        arm.set_step_observer(scene, self)
        self.after_step(scene)

    def detach(self, scene) -> None:
        arm.set_step_observer(scene, None)

    def after_step(self, scene) -> None:
        """Take a frame if the next one on the ``1 / fps`` grid of simulated time is due."""
        elapsed = float(scene.data.time) - self._t0
        if elapsed + 1e-9 < self._next * self.period:
            return
        image = self._render(self._decorate)
        self.frames.append(RecordedFrame(image, elapsed, self.current_phase))
        # the next grid point after now (a jump in time skips the frames in between)
        self._next = math.floor(elapsed / self.period + 1e-9) + 1

    def phase(self, name: str) -> None:
        self.current_phase = name

    # ------------------------------------------------------------------ frames
    def pop(self) -> list[RecordedFrame]:
        """The frames since the last ``pop`` (or ``attach``); the recorder keeps none."""
        frames, self.frames = self.frames, []
        return frames

    def _decorate(self, scn: mujoco.MjvScene) -> None:
        if self.marker is not None:
            draw_pregrasp(scn, self.marker.world_T_hand, self.marker.approach_offset)


def draw_pregrasp(scn: mujoco.MjvScene, world_T_hand: np.ndarray, approach_offset: float) -> None:
    """Add the pre-grasp marker to ``scn``: an arrow from the intermediate pose to the palm
    position along the approach (hand +z), the hand's x (red) and y (green) axes there and a
    translucent palm-sized disk. Geoms that do not fit in ``scn.maxgeom`` are left out."""
    T = np.asarray(world_T_hand, dtype=float)
    p, R = T[:3, 3], T[:3, :3]
    start = p - approach_offset * R[:, 2]
    geoms: list[tuple[int, float, np.ndarray, np.ndarray, np.ndarray]] = [
        (mujoco.mjtGeom.mjGEOM_ARROW, 0.012, start, p, MARKER_RGBA),
        (mujoco.mjtGeom.mjGEOM_CAPSULE, 0.003, p, p + AXIS_LENGTH * R[:, 0],
         np.array([0.9, 0.1, 0.1, 0.9], dtype=np.float32)),
        (mujoco.mjtGeom.mjGEOM_CAPSULE, 0.003, p, p + AXIS_LENGTH * R[:, 1],
         np.array([0.1, 0.8, 0.1, 0.9], dtype=np.float32)),
    ]
    for kind, width, a, b, rgba in geoms:
        if scn.ngeom >= scn.maxgeom:
            return
        geom = scn.geoms[scn.ngeom]
        mujoco.mjv_initGeom(geom, kind, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba)
        mujoco.mjv_connector(geom, kind, width, a, b)
        scn.ngeom += 1
    if scn.ngeom >= scn.maxgeom:
        return
    mujoco.mjv_initGeom(
        scn.geoms[scn.ngeom], mujoco.mjtGeom.mjGEOM_CYLINDER,
        np.array([PALM_RADIUS, 0.004, 0.0]), p, R.ravel(),
        np.array([1.0, 0.85, 0.1, 0.35], dtype=np.float32),
    )
    scn.ngeom += 1


def caption(image: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    """``image`` with ``lines`` of text on a dark band across its top (a new array)."""
    from PIL import Image, ImageDraw, ImageFont

    height = image.shape[0]
    size = max(10, round(height / 25))
    try:
        font = ImageFont.load_default(size=size)
    except (TypeError, OSError):  # Pillow without FreeType: the fixed bitmap font
        font = ImageFont.load_default()
    pil = Image.fromarray(np.ascontiguousarray(image[..., :3])).convert("RGBA")
    band = Image.new("RGBA", pil.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(band)
    line_h = size + max(2, size // 4)
    draw.rectangle((0, 0, pil.size[0], 4 + line_h * len(lines)), fill=(0, 0, 0, 150))
    for i, text in enumerate(lines):
        draw.text((4, 2 + i * line_h), text, fill=(255, 255, 255, 255), font=font)
    return np.asarray(Image.alpha_composite(pil, band).convert("RGB"))


def write_video(path: str | Path, images: Sequence[np.ndarray], fps: float) -> Path:
    """Write ``images`` (uint8 RGB, equal sizes) as an MP4 (H.264, imageio-ffmpeg) or, for a
    ``.gif`` path, an animated GIF (PIL). Returns the path."""
    path = Path(path)
    if not images:
        raise ValueError("no frames to write")
    suffix = path.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise ValueError(f"video file must end in .mp4 or .gif, got {path.name!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".gif":
        from PIL import Image

        pil = [Image.fromarray(im).quantize(colors=128, method=Image.Quantize.MEDIANCUT)
               for im in images]
        pil[0].save(path, save_all=True, append_images=pil[1:], loop=0, optimize=True,
                    duration=round(1000.0 / fps))
        return path
    try:
        import imageio.v2 as imageio
    except ImportError as exc:
        raise ImportError(
            "writing MP4 needs imageio and imageio-ffmpeg: pip install -e '.[video]'"
        ) from exc
    h, w = images[0].shape[:2]
    if h % 2 or w % 2:
        raise ValueError(f"MP4 (yuv420p) needs an even frame size, got {w}x{h}")
    with imageio.get_writer(path, fps=fps, codec="libx264", pixelformat="yuv420p",
                            macro_block_size=2, ffmpeg_log_level="error") as writer:
        for image in images:
            writer.append_data(image)
    return path
