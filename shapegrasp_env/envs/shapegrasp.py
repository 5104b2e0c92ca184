"""The Gymnasium environments: the paper's grasping protocol as episodes.

One class, ``ShapeGraspEnv``, runs all three scenarios; ``TripodEnv``, ``TableEnv`` and
``ClutterEnv`` fix the scene and carry the documentation of each id.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from shapegrasp_env.envs.candidates import (
    CANDIDATE_FEATURES,
    FEATURE_HIGH,
    FEATURE_LOW,
    STRATEGIES,
    CandidateTable,
    build_table,
    slot_context,
)
from shapegrasp_env.envs.config import ScenarioConfig, scenario_config
from shapegrasp_env.envs.object_pool import ObjectPool
from shapegrasp_env.envs.recording import (
    CAMERAS,
    RECORDING_SHADOW_SIZE,
    Decorate,
    FrameRecorder,
    PregraspMarker,
    RecordedFrame,
    side_camera,
)
from shapegrasp_env.envs.timings import StageTimings
from shapegrasp_env.perception import HypothesisTracker, PerceptionPipeline, centroid_pregrasp
from shapegrasp_env.sim import arm, physics, placement
from shapegrasp_env.sim import scene as scene_mod
from shapegrasp_env.sim import trial as trial_mod
from shapegrasp_env.sim.hand import HandController
from shapegrasp_env.sim.sensor import DepthFrame, DepthSensor
from shapegrasp_env.sim.viewpoints import (
    PAPER_VIEWPOINTS,
    UnreachableViewpoint,
    observe_from,
    paper_viewpoints,
)

MAX_PLACEMENT_TRIES = 20


class ShapeGraspEnv(gym.Env):
    """Shared implementation of the ShapeGrasp environments (see the subclasses' docs)."""

    metadata = {
        "render_modes": ["human", "rgb_array", "rgb_array_list", "depth_array"],
        "render_fps": 10,
    }
    scene_kind: str = "table"

    def __init__(self, render_mode: str | None = None, fast: bool = False,
                 render_fps: float | None = None, render_camera: str = "overview",
                 **kwargs: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}"
            )
        self.render_mode = render_mode
        if render_fps is not None:
            if not (isinstance(render_fps, int | float) and 0 < render_fps < float("inf")):
                raise ValueError(f"render_fps must be a positive number, got {render_fps!r}")
            self.metadata = {**type(self).metadata, "render_fps": float(render_fps)}
        if render_camera not in CAMERAS:
            raise ValueError(f"render_camera {render_camera!r} is not one of {list(CAMERAS)}")
        self.render_camera = render_camera
        # "rgb_array_list": frames every 1/render_fps s of simulated time (recording.py)
        self._recorder: FrameRecorder | None = None
        if render_mode == "rgb_array_list":
            self._recorder = FrameRecorder(self._render_rgb, self.metadata["render_fps"])
        self.config: ScenarioConfig = scenario_config(self.scene_kind, fast=fast, **kwargs)
        cfg = self.config
        self.pool = ObjectPool.from_config(cfg)
        self.n_slots = len(STRATEGIES) * cfg.slots_per_strategy
        self.candidate_features = CANDIDATE_FEATURES
        self.next_viewpoint_action = self.n_slots
        self.action_space = spaces.Discrete(self.n_slots + 1)
        self.observation_space = spaces.Dict(
            {
                "depth": spaces.Box(
                    0.0, cfg.sensor.max_range, (cfg.sensor.height, cfg.sensor.width), np.float32
                ),
                "candidates": spaces.Box(
                    np.tile(FEATURE_LOW, (self.n_slots, 1)),
                    np.tile(FEATURE_HIGH, (self.n_slots, 1)),
                    dtype=np.float32,
                ),
                "action_mask": spaces.Box(0, 1, (self.n_slots + 1,), np.int8),
            }
        )
        self.pipeline = PerceptionPipeline(cfg.perception)
        self._scene: scene_mod.Scene | None = None
        self._sensor: DepthSensor | None = None
        self._table: CandidateTable | None = None
        self._frame: DepthFrame | None = None
        self._viewer = None
        self._renderer: mujoco.Renderer | None = None
        self._placed: list[scene_mod.PlacedObject] = []
        self._remaining: list[str] = []
        self._viewpoint = 0
        self._attempts = 0
        self._sim_time = 0.0
        self._timings: dict[str, float] = {}
        self._unreachable_viewpoint = False
        self._skipped_viewpoints: list[int] = []
        self._ready = False  # a reset() has returned an observation (and none failed since)
        self._episode_end: str | None = None  # why the episode is over, once it is

    # ----------------------------------------------------------------------------- episode
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Build the episode's scene, settle the objects and observe from the first viewpoint.

        ``options`` (all optional): ``object`` (a name in the object set; clutter: a list),
        ``placement`` ("upright", "lying", "random"), ``quat`` (w, x, y, z object orientation,
        overrides placement; single-object scenes only), ``viewpoint`` (starting index),
        ``layout`` (clutter only: a named arrangement, ``"paper"`` = the paper's Fig. 10/11
        scene, envs/clutter_layouts.py).
        """
        # Until this reset has returned, step() refuses (a reset that raises leaves no episode).
        self._ready = False
        self._episode_end = None
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"object", "placement", "quat", "viewpoint", "layout"}
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {sorted(unknown)}; valid: object, "
                "placement, quat, viewpoint, layout"
            )
        start = self._start_viewpoint(options.get("viewpoint", 0))
        t0 = time.perf_counter()
        self._close_scene()
        self._scene = self._settled_scene(options)
        scene = self._scene
        self._sensor = DepthSensor(scene.model, self.config.sensor)
        if self._recorder is not None:
            self._recorder.attach(scene)
        self._remaining = list(scene.object_bodies)
        target = np.mean([scene.object_pos(b) for b in self._remaining], axis=0)
        self._viewpoints = paper_viewpoints(target)[: self.config.n_viewpoints]
        self._viewpoint = start
        self._skipped_viewpoints = []
        self._attempts = 0
        self._sim_time = 0.0
        self._timings = {"reset_ms": (time.perf_counter() - t0) * 1e3}
        obs = self._observe()
        self._ready = True
        return obs, self._info()

    def _start_viewpoint(self, value: Any) -> int:
        """The ``viewpoint`` reset option as an index, ValueError unless it is a valid one."""
        count = min(self.config.n_viewpoints, len(PAPER_VIEWPOINTS))
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise ValueError(
                f"options['viewpoint'] must be an integer in [0, {count - 1}], got {value!r}"
            )
        if not 0 <= value < count:
            raise ValueError(f"viewpoint must be in [0, {count - 1}], got {value}")
        return int(value)

    def _settled_scene(self, options: dict[str, Any]) -> scene_mod.Scene:
        """Build the scene and let the objects come to rest, the arm servoing at home.

        A sampled pose that does not come to rest (a ball rolling off, say) is drawn again, up
        to ``MAX_PLACEMENT_TRIES`` times, for the same objects (never others in their place); a
        pose given in ``options`` is not redrawn. ``SettleError`` naming the objects and what the
        last placement did when none came to rest.
        """
        kind, rng = self.scene_kind, self.np_random
        objects = self.pool.choose(kind, rng, options, self.config)
        tries = 1 if "quat" in options else MAX_PLACEMENT_TRIES
        for attempt in range(tries):
            self._placed = self.pool.place(kind, rng, options, self.config, objects=objects)
            scene = scene_mod.build_scene(self.scene_kind, self._placed, self._scene_config())
            controller = arm.ArmController(scene)
            controller.hold_joints(scene.arm_q)

            def servo_step(model, data, n, controller=controller) -> None:
                controller.update()
                physics.step(model, data, n)

            try:
                placement.settle(scene.model, scene.data, scene.object_bodies, step=servo_step)
                _check_on_support(scene)
                return scene
            except placement.SettleError as exc:
                if attempt + 1 == tries:
                    names = ", ".join(repr(o.name) for o in objects)
                    support = "tripod" if kind == "tripod" else "table"
                    placements = "placement" if tries == 1 else "placements"
                    raise placement.SettleError(
                        f"{names} did not come to rest on the {support} in {tries} "
                        f"{placements}; the last: {exc}"
                    ) from None
        raise AssertionError("unreachable")

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """One decision: a grasp trial of a slot, or the next viewpoint (see the class docs).

        RuntimeError before a successful ``reset()`` and once the episode has ended
        (terminated, truncated, or a step that raised); ValueError for an invalid action.
        """
        if not self._ready:
            raise RuntimeError("call reset() before step(): no episode has been started, or "
                               "the last reset() failed")
        if self._episode_end is not None:
            raise RuntimeError(f"episode has ended ({self._episode_end}); call reset()")
        action = self._check_action(action)
        try:
            result = self._step(action)
        except BaseException as exc:
            self._episode_end = f"the last step raised {type(exc).__name__}"
            raise
        if result[2] or result[3]:
            self._episode_end = "terminated" if result[2] else "truncated"
        return result

    def _step(self, action: int) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        self._timings = {}
        if action == self.next_viewpoint_action:
            return self._next_viewpoint()
        pregrasp = self._table.slots[action]
        self._attempts += 1
        if pregrasp is None:
            outcome_info = {"invalid_action": True, "success": False, "reason": "empty_slot"}
            terminated, truncated = self._after_attempt()
            return self._obs(), 0.0, terminated, truncated, self._info(outcome=outcome_info)
        t0 = time.perf_counter()
        object_body = self._target_body(pregrasp)
        trial_config = self._trial_config()
        if self._recorder is not None:
            self._recorder.marker = PregraspMarker(pregrasp.pose, trial_config.approach_offset)
        outcome = trial_mod.run_grasp_trial(
            self._scene, pregrasp.pose, pregrasp.preshape, trial_config, object_body
        )
        arm.announce_phase(self._scene, "held" if outcome.success else f"failed: {outcome.reason}")
        self._timings["trial_ms"] = (time.perf_counter() - t0) * 1e3
        self._sim_time += outcome.sim_time
        outcome_info = {
            "invalid_action": False,
            "success": bool(outcome.success),
            "reason": outcome.reason,
            "strategy": pregrasp.strategy,
            "score": float(pregrasp.score),
            "slot": int(action),
            "lift_height": float(outcome.lift_height),
            "sim_time": float(outcome.sim_time),
            "object": outcome.object_body,
        }
        if outcome.success and outcome.object_body in self._remaining:
            self._remaining.remove(outcome.object_body)
            if self.scene_kind == "clutter":
                self._drop_in_bin(outcome.object_body)
        terminated, truncated = self._after_attempt()
        return self._obs(), float(outcome.success), terminated, truncated, self._info(outcome_info)

    def action_masks(self) -> np.ndarray:
        """Valid actions as a bool array (sb3-contrib MaskablePPO convention)."""
        if self._table is None:
            mask = np.zeros(self.n_slots + 1, dtype=bool)
            mask[-1] = True
            return mask
        return self._table.mask.astype(bool)

    # ------------------------------------------------------------------------------ pieces
    def _check_action(self, action: Any) -> int:
        """The action as a slot index: an integer (or a one-element integer-valued array) in
        the action space; ValueError for anything else (bools, NaN, inf, 2.5, strings)."""
        expected = f"action must be an integer in [0, {self.n_slots}], got {action!r}"
        try:
            item = np.asarray(action).item()
        except (TypeError, ValueError) as exc:
            raise ValueError(expected) from exc
        if isinstance(item, bool) or not isinstance(item, (int, float)):
            raise ValueError(expected)
        if not np.isfinite(item) or item != int(item):
            raise ValueError(expected)
        value = int(item)
        if not self.action_space.contains(value):
            raise ValueError(f"action {action!r} is outside Discrete({self.n_slots + 1})")
        return value

    def _after_attempt(self) -> tuple[bool, bool]:
        """(terminated, truncated) after a grasp attempt; clutter re-observes the scene."""
        if self.scene_kind != "clutter":
            return True, False
        if not self._remaining:
            return True, False
        if self._attempts >= self.config.max_attempts:
            return False, True
        self._observe()
        return False, False

    def _next_viewpoint(self):
        if self._viewpoint + 1 >= len(self._viewpoints):
            return self._obs(), 0.0, False, True, self._info()
        self._viewpoint += 1
        obs = self._observe()
        return obs, 0.0, False, False, self._info()

    def _observe(self) -> dict[str, np.ndarray]:
        """Move to the current viewpoint, watch for ``observe_s``, fill the candidate table."""
        cfg = self.config
        scene, sensor = self._scene, self._sensor
        if self._recorder is not None:
            self._recorder.marker = None
        t0 = time.perf_counter()
        frame = self._move_to_viewpoint()
        self._timings["move_ms"] = (time.perf_counter() - t0) * 1e3
        arm.announce_phase(scene, f"observing from viewpoint {self._viewpoint}")
        tracker = HypothesisTracker(cfg.perception.tracking)
        perceive_ms = sensor_ms = 0.0
        dt = 1.0 / cfg.sensor_hz
        stable = []
        # ransac.warm_start: each frame starts from the last one of this viewpoint
        warm, previous = cfg.perception.ransac.warm_start, None
        for i in range(cfg.frames_per_viewpoint):
            if i > 0:
                self._hold_still(dt)
                t1 = time.perf_counter()
                frame = sensor.capture(scene.data, self.np_random)
                sensor_ms += (time.perf_counter() - t1) * 1e3
            t1 = time.perf_counter()
            det = self.pipeline.detect(  # the centroid candidate comes from the last frame
                frame.depth, frame.intrinsics, frame.world_T_camera, rng=self.np_random,
                previous=previous, centroid=False,
            )
            previous = det if warm else None
            stable = tracker.update(det.pregrasps, timestamp=i * dt)
            perceive_ms += (time.perf_counter() - t1) * 1e3
        self._sim_time += cfg.frames_per_viewpoint * dt
        centroid = centroid_pregrasp(
            frame.depth,
            frame.intrinsics,
            frame.world_T_camera,
            config=cfg.perception,
            rng=self.np_random,
        )
        candidates = list(stable) + ([centroid] if centroid is not None else [])
        self._frame = frame
        self._table = build_table(
            candidates,
            cfg.slots_per_strategy,
            object_site=np.array([*scene_mod.OBJECT_SITE_XY, scene_mod.TABLE_TOP_Z]),
            camera_position=frame.world_T_camera[:3, 3],
            viewpoint_fraction=self._viewpoint / max(1, cfg.n_viewpoints - 1),
            context=slot_context(scene, tracker, self._trial_config().approach_offset,
                                 [i * dt for i in range(cfg.frames_per_viewpoint)]),
        )
        self._timings.update(
            sensor_ms=sensor_ms,
            perception_ms=perceive_ms,
            observe_total_ms=(time.perf_counter() - t0) * 1e3,
        )
        return self._obs()

    def _drop_in_bin(self, body: str) -> None:
        """Take a lifted object out of the scene (as if dropped into a bin) and open the hand.

        The object stops colliding and floats (gravity compensated) at a parking spot beside
        the robot, so it cannot disturb the next decisions; the hand opens with its own motors.
        """
        scene = self._scene
        model, data = scene.model, scene.data
        body_id = model.body(body).id
        geoms = scene.object_geoms[body]
        model.geom_contype[geoms] = 0
        model.geom_conaffinity[geoms] = 0
        model.body_gravcomp[body_id] = 1.0
        qadr = model.jnt_qposadr[model.body_jntadr[body_id]]
        dadr = model.jnt_dofadr[model.body_jntadr[body_id]]
        parked = len(scene.object_bodies) - len(self._remaining)
        data.qpos[qadr : qadr + 3] = (-0.6, -0.6 + 0.25 * parked, 0.3)
        data.qvel[dadr : dadr + 6] = 0.0
        hand = HandController(model, data, scene.config.hand)
        hand.open()
        mujoco.mj_forward(model, data)
        self._hold_still(0.5)

    def _move_to_viewpoint(self) -> DepthFrame:
        """Move the wrist sensor to the current viewpoint and take a frame there.

        A viewpoint the arm cannot reach is skipped for the next one (listed in
        ``info["skipped_viewpoints"]``); if none of the remaining ones is reachable the frame is
        taken from where the arm is and ``info["unreachable_viewpoint"]`` says so.
        """
        self._unreachable_viewpoint = False
        for index in range(self._viewpoint, len(self._viewpoints)):
            arm.announce_phase(self._scene, f"moving to viewpoint {index}")
            try:
                frame = observe_from(self._scene, self._sensor, self._viewpoints[index],
                                     self.np_random)
            except UnreachableViewpoint:
                self._skipped_viewpoints.append(index)
                continue
            self._viewpoint = index
            return frame
        self._unreachable_viewpoint = True
        return self._sensor.capture(self._scene.data, self.np_random)

    def _hold_still(self, seconds: float) -> None:
        """Let ``seconds`` of physics pass with the arm servoing where it is."""
        controller = arm.ArmController(self._scene)
        controller.hold_joints(self._scene.arm_q)
        arm.run_control(self._scene, controller, seconds)

    def _obs(self) -> dict[str, np.ndarray]:
        depth = np.nan_to_num(self._frame.depth, nan=0.0).astype(np.float32)
        return {
            "depth": np.clip(depth, 0.0, self.config.sensor.max_range),
            "candidates": self._table.features.copy(),
            "action_mask": self._table.mask.copy(),
        }

    def _info(self, outcome: dict[str, Any] | None = None) -> dict[str, Any]:
        info: dict[str, Any] = {
            "viewpoint": self._viewpoint,
            "unreachable_viewpoint": self._unreachable_viewpoint,
            "skipped_viewpoints": list(self._skipped_viewpoints),
            "candidates": self._table.describe() if self._table is not None else [],
            "objects": [p.spec.name for p in self._placed],
            "objects_remaining": len(self._remaining),
            "attempts": self._attempts,
            "sim_time": self._sim_time,
            "timings_ms": StageTimings(self._timings),
        }
        if self._frame is not None:
            # The camera of obs["depth"]: perception.depth_to_world_points makes it a cloud.
            info["camera"] = {
                "intrinsics": self._frame.intrinsics.as_dict(),
                "world_T_camera": np.asarray(self._frame.world_T_camera, dtype=float).tolist(),
            }
        if outcome is not None:
            info["outcome"] = outcome
            info["invalid_action"] = outcome["invalid_action"]
        return info

    def _target_body(self, pregrasp) -> str | None:
        """The remaining object nearest the pre-grasp's primitive (None lets the trial decide)."""
        if len(self._remaining) == 1:
            return self._remaining[0]
        centre = getattr(pregrasp.primitive, "center", pregrasp.pose[:3, 3])
        dists = [np.linalg.norm(self._scene.object_pos(b) - centre) for b in self._remaining]
        return self._remaining[int(np.argmin(dists))] if dists else None

    def _scene_config(self) -> scene_mod.SceneConfig:
        return scene_mod.SceneConfig()

    def _trial_config(self) -> trial_mod.TrialConfig:
        return trial_mod.TrialConfig(hold_s=self.config.hold_s, lift_height=self.config.lift_height)

    # ----------------------------------------------------------------------------- render
    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode")
            return None
        if self._scene is None:
            raise RuntimeError("call reset() before render()")
        if self.render_mode == "depth_array":
            return self._obs()["depth"]
        if self.render_mode == "rgb_array":
            return self._render_rgb()
        if self.render_mode == "rgb_array_list":
            return [frame.image for frame in self.recorded_frames()]
        if self._viewer is None:
            import mujoco.viewer

            self._viewer = mujoco.viewer.launch_passive(self._scene.model, self._scene.data)
        self._viewer.sync()
        return None

    def recorded_frames(self) -> list[RecordedFrame]:
        """``render_mode="rgb_array_list"``: the frames since the last call, ``render()`` or
        ``reset()``, with their simulated time and protocol phase (what ``render()`` returns,
        images only)."""
        if self._recorder is None:
            raise RuntimeError(
                f"recorded_frames() needs render_mode='rgb_array_list', not {self.render_mode!r}"
            )
        return self._recorder.pop()

    def _render_rgb(self, decorate: Decorate | None = None) -> np.ndarray:
        try:
            if self._renderer is None:
                if self._recorder is not None:  # many frames: a cheaper shadow map
                    quality = self._scene.model.vis.quality
                    quality.shadowsize = min(quality.shadowsize, RECORDING_SHADOW_SIZE)
                self._renderer = mujoco.Renderer(
                    self._scene.model, self.config.render_height, self.config.render_width
                )
        except Exception as exc:  # MuJoCo raises plain Exceptions when no GL context exists
            raise RuntimeError(
                f"render_mode={self.render_mode!r} needs an OpenGL context; on a machine without "
                "a screen "
                "set MUJOCO_GL=egl (or osmesa) before importing mujoco. Original error: "
                f"{exc}"
            ) from exc
        camera = side_camera() if self.render_camera == "side" else self.render_camera
        self._renderer.update_scene(self._scene.data, camera=camera)
        if decorate is not None:
            decorate(self._renderer.scene)
        return self._renderer.render().copy()

    def _close_scene(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        self._scene = None
        self._sensor = None

    def close(self) -> None:
        self._close_scene()
        super().close()


SUNK_M = 0.02
"""An object origin at rest less than this below the support surface sank into it (a body
thinner than the contacts' penetration); farther below, it fell off."""


def _check_on_support(scene: scene_mod.Scene) -> None:
    """Raise ``SettleError`` unless every object rests on its table or tripod top.

    An object whose origin is below the support surface, or off the table top, did not: the
    message says whether it rolled off the table, fell off the support or sank into it.
    """
    surface = scene_mod.TRIPOD_TOP_Z if scene.kind == "tripod" else scene_mod.TABLE_TOP_Z
    support = "tripod top" if scene.kind == "tripod" else "table top"
    (x_lo, x_hi), (y_lo, y_hi) = scene_mod.TABLE_EXTENT_XY
    for body in scene.object_bodies:
        x, y, z = scene.object_pos(body)
        at = f"({x:.3f}, {y:.3f}, {z:.3f}) m"
        if scene.kind != "tripod" and not (x_lo <= x <= x_hi and y_lo <= y <= y_hi):
            raise placement.SettleError(
                f"{body} rolled off the table: it came to rest at {at}, outside the table top "
                f"(x {x_lo}..{x_hi}, y {y_lo}..{y_hi} m)"
            )
        if z < surface - SUNK_M:
            raise placement.SettleError(
                f"{body} fell off the {support}: it came to rest at {at}, "
                f"{surface - z:.3f} m below the {support} (z = {surface} m)"
            )
        if z < surface:
            raise placement.SettleError(
                f"{body} sank into the {support}: its origin came to rest at {at}, "
                f"{(surface - z) * 1e3:.2f} mm below the surface (z = {surface} m); it is "
                "thinner than the contact penetration, so it lies in the surface, not on it"
            )


_COMMON_DOC = """
    ## Action Space
    ``Discrete(K + 1)``, K = 5 * ``slots_per_strategy`` (default 15). Slots are grouped by
    strategy in the order ``("sphere", "cylinder", "box", "disk", "centroid")``, best score
    first within a strategy. Action ``a < K`` executes the pre-grasp of slot ``a`` as a grasp
    trial in physics; action ``K`` moves the wrist sensor to the next viewpoint. Use
    ``action_masks()`` (True = valid) or ``obs["action_mask"]``: an empty slot is a failed
    attempt (``info["invalid_action"] = True``); an action outside the space raises ValueError.

    ## Observation Space
    ``Dict``: ``"depth"`` ``Box(0, max_range, (240, 320), float32)`` (the wrist sensor's last
    frame, metres, 0 = no reading); ``"candidates"`` ``Box(low, high, (K, F), float32)``, one
    row per slot, zeros where empty, columns named in ``env.unwrapped.candidate_features``;
    ``"action_mask"`` ``Box(0, 1, (K + 1,), int8)``.

    ## Rewards
    1.0 when the executed grasp lifts the object 30 cm and still holds it after the 10 s hold;
    0.0 otherwise (failed trial, empty slot, viewpoint change).

    ## Episode End
    Tripod / Table: terminated after the first grasp attempt; truncated when "next viewpoint"
    is chosen at the last viewpoint. Clutter: terminated when the table is clear; truncated after
    ``max_attempts`` attempts or "next viewpoint" at the last viewpoint.

    ## Arguments
    ``gym.make(id, render_mode=None, fast=False, render_fps=None, render_camera="overview",
    **overrides)``: ``render_mode`` is one of "human" (MuJoCo viewer), "rgb_array" (scene
    camera ``render_camera``: "overview" or "side"; needs OpenGL, e.g. ``MUJOCO_GL=egl``),
    "rgb_array_list" (the same camera every ``1 / render_fps`` s of simulated time, default
    ``metadata["render_fps"]`` = 10: ``render()`` returns the frames since the last
    ``render()``/``reset()``, viewpoint moves, observation and the grasp trial with the chosen
    pre-grasp drawn), "depth_array" (the wrist sensor). ``fast=True`` selects
    the learning configuration (0.6 s observation at 5 Hz instead of 3 s at 10 Hz, same
    physics). Any field of
    ``shapegrasp_env.envs.config.ScenarioConfig`` can be overridden: ``objects``,
    ``procedural``, ``procedural_seed``, ``procedural_classes`` (e.g. ``("blob",)``: only
    those generated classes), ``objects_dir``, ``placement``, ``n_viewpoints``,
    ``slots_per_strategy``, ``observe_s``, ``sensor_hz``, ``hold_s``, ``sensor={...}``,
    ``perception={...}`` (e.g. ``perception={"refine": {"enabled": False}}`` for the ablation).
    ``reset(seed=..., options={"object": name, "placement": "upright"|"lying"|"random",
    "quat": (w, x, y, z), "viewpoint": i})`` chooses the episode exactly (the paper's protocol);
    without options they are drawn from ``self.np_random``.

    ## Version History
    * v0: initial version.
"""


class TripodEnv(ShapeGraspEnv):
    __doc__ = (
        """ShapeGrasp-Tripod-v0: grasp one unknown object held on a sticky tripod.

    ## Description
    The paper's experiment A (hand/object shape match without environmental constraints): a
    PUMA 560 with a Barrett BH8-262 and a wrist depth sensor observes one object resting on a
    thin sticky post, perceives it with the four shape descriptors (segment soup + RANSAC) and
    the centroid baseline, and the agent picks which pre-grasp to execute.

    ## Starting State
    One object of the set, in a seeded pose on the tripod's top, settled; the arm at the first
    viewpoint of the five (Fig. 7), after a full observation.
    """
        + _COMMON_DOC
    )
    scene_kind = "tripod"


class TableEnv(ShapeGraspEnv):
    __doc__ = (
        """ShapeGrasp-Table-v0: grasp one unknown object from a table top.

    ## Description
    The paper's experiment B (simple environmental constraints): as the tripod scenario, but the
    object lies on a table, which the hand may use (fingertips sliding along it) and which the
    environment-constraint refinement exploits to choose pre-grasp poses.

    ## Starting State
    One object in a seeded pose (upright, lying or rotated) on the table, settled; the arm at
    the starting viewpoint (``options["viewpoint"]``, default 0) after a full observation.
    """
        + _COMMON_DOC
    )
    scene_kind = "table"


class ClutterEnv(ShapeGraspEnv):
    __doc__ = (
        """ShapeGrasp-Clutter-v0: clear a table of several unknown objects.

    ## Description
    The paper's experiment C (complex environmental constraints): several objects (default 5)
    on the table. A successful grasp removes the lifted object from the scene (as if dropped
    into a bin) and the scene is observed again; the agent decides again.

    ## Starting State
    ``clutter_objects`` objects at seeded, non-overlapping positions around the object site,
    settled; the arm at the starting viewpoint after a full observation.
    """
        + _COMMON_DOC
    )
    scene_kind = "clutter"
