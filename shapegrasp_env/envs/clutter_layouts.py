"""Named clutter layouts: fixed arrangements of objects, chosen by the reset option ``layout``.

``"paper"`` is the paper's clutter scene (Sec. V-C, Figs. 10 and 11) as far as the figures
show it: five household objects on the table, stacked and touching, the grasps chosen were a
box, a sphere and cylinders, and the last object, a bottle, stood close to the table's edge.
Here: a tea box standing at the object site with a sponge lying on top of it (stacked), a
tennis ball against its far side and a soda can against its right side (touching), and a
water bottle standing 4 cm from the table's left edge. Positions are computed from the objects'
extents (``object_points``) with ``CONTACT_GAP_M`` between touching faces, so the objects
touch once they have settled; the layout has no random part (the seed drives the sensor noise
and RANSAC).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from shapegrasp_env.sim.object_spec import ObjectSpec
from shapegrasp_env.sim.objects import get_object, object_points
from shapegrasp_env.sim.scene import OBJECT_SITE_XY, TABLE_TOP_Z, PlacedObject

CONTACT_GAP_M = 0.0
"""Gap left between touching objects (and under each object) before they settle."""
TABLE_LEFT_EDGE_Y = 0.40
"""World y of the table's left edge (scenes/clutter.xml: top 0.8 m wide, centred at y 0)."""
LAYOUTS = ("paper",)
PAPER_OBJECTS = ("tea_box", "sponge", "tennis_ball", "soda_can", "water_bottle")


def layout_objects(name: str) -> tuple[str, ...]:
    """The object names of layout ``name`` (ValueError for an unknown layout)."""
    if name != "paper":
        raise ValueError(f"unknown clutter layout {name!r}; choose from {list(LAYOUTS)}")
    return PAPER_OBJECTS


def _extent(obj: ObjectSpec) -> tuple[np.ndarray, np.ndarray]:
    points = object_points(obj)
    return points.min(axis=0), points.max(axis=0)


def paper_layout(objects: dict[str, ObjectSpec] | None = None) -> list[PlacedObject]:
    """The paper's scene (module docstring), upright objects, bodies named ``<name>_<i>`` as
    the env names clutter objects. ``objects`` maps names to specs (default: the named set)."""
    spec = {n: (objects or {}).get(n) or get_object(n) for n in PAPER_OBJECTS}
    lo = {n: _extent(spec[n])[0] for n in PAPER_OBJECTS}
    hi = {n: _extent(spec[n])[1] for n in PAPER_OBJECTS}
    gap = CONTACT_GAP_M
    cx, cy = OBJECT_SITE_XY
    box = "tea_box"
    box_top = TABLE_TOP_Z + gap + (hi[box][2] - lo[box][2])

    def on_table(n: str) -> float:
        return TABLE_TOP_Z + gap - lo[n][2]

    poses = {
        box: (cx, cy, on_table(box)),
        "sponge": (cx, cy, box_top + gap - lo["sponge"][2]),
        "tennis_ball": (cx + hi[box][0] + gap - lo["tennis_ball"][0], cy, on_table("tennis_ball")),
        "soda_can": (cx, cy + lo[box][1] - gap - hi["soda_can"][1], on_table("soda_can")),
        "water_bottle": (cx, TABLE_LEFT_EDGE_Y - 0.04 - hi["water_bottle"][1],
                         on_table("water_bottle")),
    }
    identity = (1.0, 0.0, 0.0, 0.0)
    return [PlacedObject(replace(spec[n], name=f"{n}_{i}"), tuple(float(v) for v in poses[n]),
                         identity) for i, n in enumerate(PAPER_OBJECTS)]
