"""Measurements behind docs/evaluation.md, "The paper's findings side by side" (issue 15).

Each function measures one of the paper's findings in the simulation without changing its
defaults: every override (the hand's friction, the breakaway torque) is applied to one
scene's compiled model or config for the measurement and undone afterwards.

- ``friction_combination``: how MuJoCo 4 combines two geoms' friction (a tiny tilted-plane
  scene): the larger of the two by default, an explicit ``<pair>`` or a higher ``priority``
  overrides it.
- ``probe_strategies``: from one observation, the trial of each strategy's best pre-grasp,
  whatever its score (the state-restore probe), with the primitive, the pre-grasp's
  reachability and what the robot touched on the way (``ContactLog``). Run over the
  experiments' seeds it gives each strategy's outcome at every threshold.
- ``set_hand_object_friction``: the sliding friction of every hand-object pair of a built
  scene (the override of the friction finding).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from shapegrasp_env.envs.candidates import CANDIDATE_FEATURES, STRATEGIES
from shapegrasp_env.evaluation import probe
from shapegrasp_env.sim import arm as arm_mod

_FEATURE = {name: i for i, name in enumerate(CANDIDATE_FEATURES)}


# ------------------------------------------------------------------ MuJoCo friction combination
def _tilted_block_slide(mu_plane: float, mu_block: float, pair_mu: float | None = None,
                        plane_priority: int | None = None, tilt_deg: float = 20.0
                        ) -> tuple[float, float | None]:
    """Distance (m) a 0.1 kg block slides in 1 s on a plane tilted ``tilt_deg`` after 1 s of
    settling, and the friction of its contact (None when it has left the plane)."""
    priority = f'priority="{plane_priority}"' if plane_priority is not None else ""
    pair = ("" if pair_mu is None else
            f'<contact><pair geom1="plane" geom2="block" condim="3" '
            f'friction="{pair_mu} {pair_mu} 0.005 0.0001 0.0001"/></contact>')
    xml = f"""<mujoco><option timestep="0.002" cone="elliptic"/><worldbody>
      <geom name="plane" type="box" size="1 1 0.01" euler="0 {tilt_deg} 0"
            friction="{mu_plane} 0.005 0.0001" {priority}/>
      <body pos="0 0 0.035" euler="0 {tilt_deg} 0"><freejoint/>
        <geom name="block" type="box" size="0.02 0.02 0.02" mass="0.1"
              friction="{mu_block} 0.005 0.0001"/></body></worldbody>{pair}</mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, 500)
    start = data.qpos[:3].copy()
    mujoco.mj_step(model, data, 500)
    mu = float(data.contact.friction[0][0]) if data.ncon else None
    return float(np.linalg.norm(data.qpos[:3] - start)), mu


def friction_combination(tilt_deg: float = 20.0) -> list[dict[str, Any]]:
    """Which friction a contact gets in this MuJoCo: a block on a plane tilted so that it
    slides iff the contact's friction is below tan(tilt) (0.364 at 20 deg)."""
    cases = [("both low", 0.1, 0.1, None, None), ("plane low, block high", 0.1, 1.0, None, None),
             ("plane high, block low", 1.0, 0.1, None, None),
             ("hand 0.5 vs globe 0.25 (geoms)", 0.5, 0.25, None, None),
             ("explicit pair 0.1 over geoms 1.0/1.0", 1.0, 1.0, 0.1, None),
             ("plane low with priority 1, block high", 0.1, 1.0, None, 1)]
    out = []
    for name, a, b, pair, prio in cases:
        slid, mu = _tilted_block_slide(a, b, pair, prio, tilt_deg)
        out.append({"case": name, "plane": a, "block": b, "pair": pair, "priority": prio,
                    "contact_friction": mu, "slid_m": slid,
                    "slides": slid > 0.05, "tan_tilt": math.tan(math.radians(tilt_deg)),
                    "mujoco": mujoco.__version__})
    return out


@contextmanager
def set_hand_object_friction(scene, mu: float) -> Iterator[None]:
    """Sliding friction ``mu`` on every explicit hand-object pair of ``scene`` (torsional and
    rolling unchanged), restored on exit. The pairs are where hand-object friction lives
    (sim/scene.py, ``_add_hand_pairs``); the model is compiled, so this is the override."""
    if not (mu >= 0 and math.isfinite(mu)):
        raise ValueError(f"friction must be finite and >= 0, got {mu}")
    m = scene.model
    hand = set(int(g) for g in scene.hand_geoms)
    rows = [i for i in range(m.npair)
            if int(m.pair_geom1[i]) in hand or int(m.pair_geom2[i]) in hand]
    if not rows:
        raise ValueError("the scene has no hand-object contact pairs")
    saved = m.pair_friction[rows].copy()
    m.pair_friction[rows, 0] = mu
    m.pair_friction[rows, 1] = mu
    try:
        yield
    finally:
        m.pair_friction[rows] = saved


# ------------------------------------------------------------------ what the robot touched
@dataclass
class ContactLog:
    """Step observer: per protocol phase, the names of the geoms a robot geom touched
    (``"<robot geom>|<other geom>"``), and the touches of static environment geoms by the arm
    (not the hand)."""

    scene: Any
    phase_name: str = "start"
    touched: dict[str, set[str]] = field(default_factory=dict)

    def phase(self, name: str) -> None:
        self.phase_name = name

    def after_step(self, scene) -> None:
        d, m = scene.data, scene.model
        robot = scene.robot_geoms
        for c in range(d.ncon):
            if d.contact.efc_address[c] < 0:
                continue
            g1, g2 = (int(g) for g in d.contact.geom[c])
            in1, in2 = g1 in robot, g2 in robot
            if in1 == in2:
                continue
            mine, other = (g1, g2) if in1 else (g2, g1)
            key = f"{_geom_name(m, mine)}|{_geom_name(m, other)}"
            self.touched.setdefault(self.phase_name, set()).add(key)

    def as_dict(self) -> dict[str, list[str]]:
        return {k: sorted(v) for k, v in self.touched.items()}


def _geom_name(model: mujoco.MjModel, g: int) -> str:
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
    if name:
        return name
    return f"{mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[g])}#geom"


@contextmanager
def observing(scene, observer) -> Iterator[None]:
    """Install ``observer`` as the scene's step observer for the block (then none again)."""
    arm_mod.set_step_observer(scene, observer)
    try:
        yield
    finally:
        arm_mod.set_step_observer(scene, None)


# ------------------------------------------------------------------ per-strategy probe
def best_slot(features: np.ndarray, strategy: str, slots_per_strategy: int) -> int | None:
    """The filled slot of ``strategy`` with the highest score (what its policy would take at
    a threshold at or below that score), None when it has none."""
    k = STRATEGIES.index(strategy)
    rows = range(k * slots_per_strategy, (k + 1) * slots_per_strategy)
    filled = [i for i in rows if features[i, _FEATURE["valid"]] > 0.5]
    if not filled:
        return None
    return max(filled, key=lambda i: (float(features[i, _FEATURE["score"]]), -i))


def primitive_summary(primitive: Any) -> dict[str, Any]:
    """The fitted primitive as plain numbers, with its lowest point (m, world z): a box face's
    lowest corner, a disk's lowest rim point, the bottom of a sphere/cylinder."""
    if primitive is None:
        return {}
    out: dict[str, Any] = {"kind": primitive.kind,
                           "center": [float(x) for x in primitive.center]}
    c = np.asarray(primitive.center, dtype=float)
    if primitive.kind == "box":
        R, size = np.asarray(primitive.rotation), np.asarray(primitive.size)
        corners = [c + sx * size[0] / 2 * R[:, 0] + sy * size[1] / 2 * R[:, 1]
                   for sx in (-1, 1) for sy in (-1, 1)]
        out.update(size=[float(x) for x in size], normal=[float(x) for x in R[:, 2]],
                   lowest_z=float(min(p[2] for p in corners)))
    elif primitive.kind == "disk":
        n = np.asarray(primitive.normal, dtype=float)
        out.update(radius=float(primitive.radius), normal=n.tolist(),
                   lowest_z=float(c[2] - primitive.radius * math.sqrt(max(0.0, 1 - n[2] ** 2))))
    elif primitive.kind == "sphere":
        out.update(radius=float(primitive.radius), lowest_z=float(c[2] - primitive.radius))
    elif primitive.kind == "cylinder":
        a = np.asarray(primitive.axis, dtype=float)
        out.update(radius=float(primitive.radius), height=float(primitive.height),
                   axis=a.tolist(), lowest_z=float(c[2] - abs(a[2]) * primitive.height / 2
                                                   - primitive.radius * math.sqrt(
                                                       max(0.0, 1 - a[2] ** 2))))
    return out


def probe_strategies(env: gym.Env, seed: int, options: dict[str, Any],
                     strategies: Sequence[str], frictions: Sequence[float | None] = (None,)
                     ) -> list[dict[str, Any]]:
    """Reset ``env`` with ``seed``/``options`` and run, from that one observation, the trial of
    each strategy's best pre-grasp (any score), once per hand-object friction in
    ``frictions`` (None: the scene's own). One record per (strategy, friction): the strategy's
    best score, the slot's reachability features, the primitive, the outcome, the trial's
    diagnosis and the robot's contacts per phase. Outcomes are what ``env.step`` would give
    (``probe`` restores the observation's state before each trial)."""
    obs, info = env.reset(seed=seed, options=options)
    base = env.unwrapped
    spp = base.config.slots_per_strategy
    feats = np.asarray(obs["candidates"])
    snap = probe.snapshot(env)
    records = []
    try:
        for strategy in strategies:
            slot = best_slot(feats, strategy, spp)
            row: dict[str, Any] = {"seed": int(seed), "options": dict(options),
                                   "object": info["objects"][0], "strategy": strategy,
                                   "viewpoint": int(info["viewpoint"]),
                                   "skipped_viewpoints": list(info.get("skipped_viewpoints", [])),
                                   "slot": slot}
            if slot is None:
                records.append({**row, "best_score": None})
                continue
            pregrasp = base._table.slots[slot]
            f = feats[slot]
            row.update(best_score=float(f[_FEATURE["score"]]),
                       preshape=pregrasp.preshape,
                       approach=[float(x) for x in pregrasp.pose[:3, 2]],
                       palm=[float(x) for x in pregrasp.pose[:3, 3]],
                       reach_pregrasp=bool(f[_FEATURE["reach_pregrasp"]] > 0.5),
                       reach_intermediate=bool(f[_FEATURE["reach_intermediate"]] > 0.5),
                       accessibility=float(f[_FEATURE["accessibility"]]),
                       primitive=primitive_summary(pregrasp.primitive))
            for mu in frictions:
                probe.restore(env, snap)
                log = ContactLog(base._scene)
                with observing(base._scene, log):
                    if mu is None:
                        trial = probe.run_slot_trial(env, slot)
                    else:
                        with set_hand_object_friction(base._scene, mu):
                            trial = probe.run_slot_trial(env, slot)
                records.append({**row, "friction": mu, "success": trial.success,
                                "reason": trial.reason, "lift_height": trial.lift_height,
                                "diagnosis": trial.diagnosis, "contacts": log.as_dict()})
    finally:
        probe.restore(env, snap)
    return records


# ------------------------------------------------------------------ accessibility sweep
def accessibility_hits(env: gym.Env, seed: int, options: dict[str, Any],
                       support_z: float, object_xy_radius: float = 0.08) -> list[dict[str, Any]]:
    """Reset ``env`` and, on the observation's last depth frame, run the perception with the
    accessibility veto off (``max_collisions`` unbounded) to see every pre-grasp the sweep
    would judge; per pre-grasp: strategy, score before the sweep's factor, the colliding points
    (320x240 pixel units, what the veto compares with ``max_collisions``), the score factor
    the sweep would apply (``factor``), whether it vetoes, and where the points lie:
    on the object (within ``object_xy_radius`` of its centre and > 5 mm above ``support_z``),
    on the support (within 5 mm of it) or elsewhere, and the palm's height above the support."""
    from dataclasses import replace

    from shapegrasp_env.perception import PerceptionPipeline
    from shapegrasp_env.perception.camera import CameraIntrinsics
    from shapegrasp_env.perception.config import scaled_px
    from shapegrasp_env.perception.environment import environment_cloud
    from shapegrasp_env.perception.normals import estimate_surface, point_image

    obs, info = env.reset(seed=seed, options=options)
    base = env.unwrapped
    cfg = base.pipeline.config
    # no veto and no score factor: every pre-grasp comes out with its collision count
    open_cfg = replace(cfg, accessibility=replace(cfg.accessibility, max_collisions=10**9,
                                                  collision_scale=1e12))
    intr = CameraIntrinsics(**info["camera"]["intrinsics"])
    T = np.asarray(info["camera"]["world_T_camera"], dtype=float)
    depth = np.asarray(obs["depth"], dtype=np.float32)
    det = PerceptionPipeline(open_cfg).detect(depth, intr, T, np.random.default_rng(0))
    w, ref = intr.width, cfg.normals.reference_width
    points, valid = point_image(depth, intr, cfg.min_depth, cfg.max_depth)
    window = max(3, scaled_px(cfg.normals.window_px, w, ref, odd=True))
    surface = estimate_surface(points, valid, window, cfg.normals.min_valid_fraction)
    cloud = environment_cloud(surface, scaled_px(cfg.accessibility.stride, w, ref), intr.fx,
                              intr.fy)
    world_pts = cloud.points @ T[:3, :3].T + T[:3, 3]
    centre = base._scene.object_pos(base._remaining[0])
    on_object = ((np.linalg.norm(world_pts[:, :2] - centre[:2], axis=1) < object_xy_radius)
                 & (world_pts[:, 2] > support_z + 0.005))
    on_support = np.abs(world_pts[:, 2] - support_z) < 0.005
    ac = cfg.accessibility
    rows = []
    for pg in det.pregrasps:
        local = (world_pts - pg.pose[:3, 3]) @ pg.pose[:3, :3]
        hit = ((np.abs(local[:, 0]) < ac.half_x) & (np.abs(local[:, 1]) < ac.half_y)
               & (local[:, 2] > -ac.sweep_length) & (local[:, 2] < ac.front_margin))
        scale = cloud.pixel_area_scale
        rows.append({"seed": int(seed), "options": dict(options), "strategy": pg.strategy,
                     "score_before_sweep": float(pg.score),
                     "factor": float(math.exp(-pg.collisions / ac.collision_scale)),
                     "collisions": int(pg.collisions),
                     "vetoed": bool(pg.collisions > ac.max_collisions),
                     "hits_object": float(np.count_nonzero(hit & on_object) * scale),
                     "hits_support": float(np.count_nonzero(hit & on_support) * scale),
                     "hits_other": float(np.count_nonzero(hit & ~on_object & ~on_support)
                                         * scale),
                     "palm_above_support": float(pg.pose[2, 3] - support_z),
                     "approach": [float(x) for x in pg.pose[:3, 2]],
                     "primitive": primitive_summary(pg.primitive)})
    return rows
