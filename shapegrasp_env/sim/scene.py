"""Scene assembly: scene XML (environment + PUMA 560) + Barrett hand + objects, via MjSpec.

``build_scene`` loads ``assets/scenes/<kind>.xml`` (which includes the robot-only PUMA file),
attaches the hand at the arm's ``flange`` site and the objects as free bodies, adds the
hand-object contact pairs (their friction combines the hand material's with the object's) and
a ``home`` keyframe, and compiles. ``Scene`` owns the model and data and caches ids by name.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np

from shapegrasp_env.config import NON_NEGATIVE, check_fields
from shapegrasp_env.sim.hand import HandConfig
from shapegrasp_env.sim.object_spec import ObjectSpec, add_object

ASSETS = Path(__file__).resolve().parent.parent / "assets"
SCENE_XML = {kind: ASSETS / "scenes" / f"{kind}.xml" for kind in ("tripod", "table", "clutter")}
HAND_XML = ASSETS / "barrett_bh8_262" / "bh8_262.xml"

SceneKind = Literal["tripod", "table", "clutter"]

TABLE_TOP_Z: float = 0.40
"""World z of the table top (table.xml: box centre 0.38, half height 0.02)."""
OBJECT_SITE_XY: tuple[float, float] = (0.62, 0.15)
"""Where an object sits on the table / the tripod's sticky top: in front of the base, on the side of
the shoulder offset (d3), where side approaches from four directions and top-down grasps are
all reachable (docs/robot.md, reachability)."""
TRIPOD_TOP_Z: float = 0.50
"""World z of the tripod's sticky pad top (tripod.xml)."""
TABLE_EXTENT_XY: tuple[tuple[float, float], tuple[float, float]] = ((0.25, 0.85), (-0.40, 0.40))
"""x and y ranges of the table top."""

ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 7))
HAND_JOINTS = ("f1_spread", "f2_spread", "f1_inner", "f1_outer", "f2_inner", "f2_outer",
               "f3_inner", "f3_outer")
HOME_ARM_Q: tuple[float, ...] = (0.34, 1.55, -3.35, 0.0, -1.34, -2.80)
"""Home: upper arm up, forearm forward, palm 0.45 m in front of the base at 0.85 m pointing down
(hand x along world +x); clear of table and tripod. Found with solve_ik."""


@dataclass(frozen=True)
class PlacedObject:
    """An object and its initial world pose (quat w, x, y, z)."""

    spec: ObjectSpec
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class SceneConfig:
    """Physics settings of a scene (defaults: see docs/robot.md)."""

    timestep: float = 0.002
    """2 ms: stable with implicitfast and the hand servos; 40x-real-time budget."""
    hand_friction: float = 0.5
    """Sliding friction of the hand's anodised aluminium cover (hand side of each contact)."""
    hand_object_condim: int = 4
    """Contact dimension of hand-object pairs; 4 adds torsional friction (soft finger pads)."""
    tripod_adhesion: float = 1.0
    """Control of the tripod's adhesion actuator (0 = not sticky, 1 = the XML's gain)."""
    hand: HandConfig = field(default_factory=HandConfig)

    def __post_init__(self) -> None:
        check_fields(self, default=NON_NEGATIVE)  # finite numbers (shapegrasp_env/config.py)
        if not (0 < self.timestep <= 0.01):
            raise ValueError(f"SceneConfig.timestep must be in (0, 0.01], got {self.timestep}")
        if not (self.hand_friction > 0 and math.isfinite(self.hand_friction)):
            raise ValueError(
                f"SceneConfig.hand_friction must be positive, got {self.hand_friction}")
        if self.hand_object_condim not in (1, 3, 4, 6):
            raise ValueError(f"SceneConfig.hand_object_condim must be 1, 3, 4 or 6, got "
                             f"{self.hand_object_condim}")
        if not (0.0 <= self.tripod_adhesion <= 1.0):
            raise ValueError(
                f"SceneConfig.tripod_adhesion must be in [0, 1], got {self.tripod_adhesion}")


class Scene:
    """A compiled scene: model, data and ids looked up once by name."""

    def __init__(self, model: mujoco.MjModel, kind: str, object_bodies: list[str],
                 config: SceneConfig) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.kind = kind
        self.object_bodies = list(object_bodies)
        self.config = config
        m = model
        self.arm_qadr = np.array([m.joint(j).qposadr[0] for j in ARM_JOINTS])
        self.arm_dofadr = np.array([m.joint(j).dofadr[0] for j in ARM_JOINTS])
        self.arm_act = np.array([m.actuator(j).id for j in ARM_JOINTS])
        self.arm_range = m.jnt_range[[m.joint(j).id for j in ARM_JOINTS]].copy()
        self.palm_site = m.site("palm").id
        self.key_home = m.key("home").id
        robot_bodies = {m.body(b).id for b in ("puma_base", "bh8_palm")}
        self.hand_bodies = _subtree(m, m.body("bh8_palm").id)
        self.arm_bodies = _subtree(m, m.body("puma_base").id) - self.hand_bodies
        robot_bodies |= self.hand_bodies | self.arm_bodies
        self.hand_geoms = np.array(sorted(g for g in range(m.ngeom)
                                          if m.geom_bodyid[g] in self.hand_bodies
                                          and m.geom_contype[g] != 0))
        self.robot_geoms = np.array(sorted(g for g in range(m.ngeom)
                                           if m.geom_bodyid[g] in robot_bodies
                                           and (m.geom_contype[g] or m.geom_conaffinity[g])))
        self.object_body_ids = {name: m.body(name).id for name in self.object_bodies}
        self.object_geoms = {name: np.nonzero(m.geom_bodyid == bid)[0]
                             for name, bid in self.object_body_ids.items()}
        # boolean lookups over geom ids for the per-step contact checks (cheaper than np.isin)
        self.is_hand_geom = np.zeros(m.ngeom, dtype=bool)
        self.is_hand_geom[self.hand_geoms] = True
        self.is_robot_geom = np.zeros(m.ngeom, dtype=bool)
        self.is_robot_geom[self.robot_geoms] = True
        self.is_object_geom = {name: np.isin(np.arange(m.ngeom), geoms)
                               for name, geoms in self.object_geoms.items()}
        self.adhesion_act = m.actuator("tripod_adhesion").id if kind == "tripod" else None
        self.reset()

    def reset(self) -> None:
        """Arm at the ``home`` keyframe, hand open, objects at their placed poses, at rest."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.key_home)
        self.data.ctrl[:] = 0.0
        if self.adhesion_act is not None:
            self.data.ctrl[self.adhesion_act] = self.config.tripod_adhesion
        mujoco.mj_forward(self.model, self.data)

    @property
    def arm_q(self) -> np.ndarray:
        return self.data.qpos[self.arm_qadr].copy()

    def palm_pose(self) -> np.ndarray:
        """4x4 world pose of the ``palm`` site (the hand frame)."""
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[self.palm_site].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[self.palm_site]
        return T

    def object_pos(self, name: str) -> np.ndarray:
        return self.data.xpos[self.object_body_ids[name]].copy()

    def hand_object_contacts(self, name: str) -> int:
        """Number of active contacts between hand geoms and object ``name``."""
        n = self.data.ncon
        if n == 0:
            return 0
        geom = self.data.contact.geom[:n]
        active = self.data.contact.efc_address[:n] >= 0
        on_obj = self.is_object_geom[name][geom]
        on_hand = self.is_hand_geom[geom]
        pair = (on_obj[:, 0] & on_hand[:, 1]) | (on_obj[:, 1] & on_hand[:, 0])
        return int(np.count_nonzero(pair & active))


def _subtree(model: mujoco.MjModel, root: int) -> set[int]:
    out = {root}
    for b in range(root + 1, model.nbody):
        if model.body_parentid[b] in out:
            out.add(b)
    return out


def build_scene(kind: SceneKind, objects: Sequence[PlacedObject] = (),
                config: SceneConfig | None = None) -> Scene:
    """Assemble and compile a scene of ``kind`` with ``objects``; raises ValueError on bad input."""
    if kind not in SCENE_XML:
        raise ValueError(f"scene kind must be one of {sorted(SCENE_XML)}, got {kind!r}")
    config = config or SceneConfig()
    spec = mujoco.MjSpec.from_file(str(SCENE_XML[kind]))
    spec.option.timestep = config.timestep
    hand = mujoco.MjSpec.from_file(str(HAND_XML))
    spec.attach(hand, site=spec.site("flange"), prefix=_HAND_PREFIX)
    _strip_prefix(spec, _HAND_PREFIX)
    for key in list(spec.keys):
        spec.delete(key)
    # gravity of arm and hand is compensated by the (ideal) arm/hand controllers
    for body in spec.bodies:
        if body.name in ("puma_base",) or _is_robot_body(spec, body):
            body.gravcomp = 1.0

    names: list[str] = []
    for i, placed in enumerate(objects):
        if not isinstance(placed, PlacedObject):
            raise ValueError(f"objects[{i}] must be a PlacedObject, got {type(placed).__name__}")
        name = placed.spec.name if placed.spec.name not in names else f"{placed.spec.name}_{i}"
        if spec.body(name) is not None:
            raise ValueError(f"object name {name!r} clashes with a scene body")
        names.append(add_object(spec, placed.spec, placed.pos, placed.quat, body_name=name))
        _add_hand_pairs(spec, name, placed.spec.friction, config)

    qpos = [*HOME_ARM_Q, *([0.0] * len(HAND_JOINTS))]
    for placed in objects:
        qpos += [*map(float, placed.pos), *_unit_quat(placed.quat)]
    spec.add_key(name="home", qpos=qpos)
    model = spec.compile()
    return Scene(model, kind, names, config)


_HAND_PREFIX = "bh8:"


def _strip_prefix(spec: mujoco.MjSpec, prefix: str) -> None:
    """Drop the attach prefix from the hand's names (and the references to them), so that the
    contract names (site ``palm``, camera ``wrist_depth``) hold. Materials keep the prefix."""
    def strip(name: str) -> str:
        return name[len(prefix):] if name.startswith(prefix) else name

    for elements in (spec.bodies, spec.geoms, spec.sites, spec.joints, spec.actuators,
                     spec.cameras, spec.equalities):
        for element in elements:
            element.name = strip(element.name)
    for eq in spec.equalities:
        eq.name1, eq.name2 = strip(eq.name1), strip(eq.name2)
    for act in spec.actuators:
        act.target = strip(act.target)


def _is_robot_body(spec: mujoco.MjSpec, body: mujoco.MjsBody) -> bool:
    b = body
    while b is not None and b.name != "world":
        if b.name == "puma_base":
            return True
        b = b.parent
    return False


def _add_hand_pairs(spec: mujoco.MjSpec, body_name: str, object_friction: float,
                    config: SceneConfig) -> None:
    """Explicit hand-object contact pairs; friction = geometric mean of hand and object."""
    mu = math.sqrt(config.hand_friction * object_friction)
    hand_geoms = [g.name for g in spec.geoms
                  if g.name.startswith(("bh8_palm_", "f1_", "f2_", "f3_")) and g.contype == 2]
    obj_geoms = [g.name for g in spec.body(body_name).geoms]
    for hg in hand_geoms:
        for og in obj_geoms:
            spec.add_pair(geomname1=hg, geomname2=og, condim=config.hand_object_condim,
                          friction=[mu, mu, 0.005, 0.0001, 0.0001])


def _unit_quat(q: Sequence[float]) -> list[float]:
    arr = np.asarray(q, dtype=float)
    n = np.linalg.norm(arr)
    if arr.shape != (4,) or not n > 0:
        raise ValueError(f"quaternion must be 4 numbers with nonzero norm, got {q}")
    return list(arr / n)
