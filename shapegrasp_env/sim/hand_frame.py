"""The hand-frame convention in one place, and a helper to build pre-grasp poses with it.

Hand frame (contract, docs/robot.md "Hand frame"), origin at the ``palm`` site in the palm centre::

        finger 3            fingers 1, 2          +z: approach, out of the palm
           |                  |    |              +x: from finger 3 toward fingers 1/2
           |                  |    |
        ===+======= palm ======+====+===          +y: completes it, y = z cross x
                    ^ z
                    |
              <-----+-----> x        (y into the page)
             f3 side   f1/f2 side

Cylindrical preshape (spread 0): fingers 1 and 2 side by side at y = +-25 mm, finger 3
opposite; the fingers curl in the hand x-z plane, so a grasped cylinder's axis lies along
hand +-y. Spherical preshape (spread 60 deg): the three fingers close along directions
~120 deg apart around z.
"""

from __future__ import annotations

import numpy as np


def hand_pose(position: np.ndarray | tuple[float, float, float],
              approach: np.ndarray | tuple[float, float, float],
              y_axis: np.ndarray | tuple[float, float, float]) -> np.ndarray:
    """4x4 ``world_T_hand`` with the palm at ``position``, hand +z along ``approach`` and hand
    +y along ``y_axis`` (made orthogonal to the approach; e.g. a cylinder's axis)."""
    z = np.asarray(approach, dtype=float)
    y = np.asarray(y_axis, dtype=float)
    if z.shape != (3,) or y.shape != (3,) or not np.linalg.norm(z) > 0:
        raise ValueError("approach and y_axis must be nonzero 3-vectors")
    z = z / np.linalg.norm(z)
    y = y - np.dot(y, z) * z
    if np.linalg.norm(y) < 1e-9:
        raise ValueError("y_axis must not be parallel to the approach direction")
    y = y / np.linalg.norm(y)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([np.cross(y, z), y, z])
    T[:3, 3] = np.asarray(position, dtype=float)
    return T
