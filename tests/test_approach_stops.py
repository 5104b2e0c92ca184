"""``scripts/approach_stops.py``: trials grouped by where the guarded approach first touched
the table and by how far short of the pre-grasp the palm stopped."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from script_module import load_script


def _module():
    return load_script("approach_stops")


def _trials() -> dict[str, np.ndarray]:
    """Five trials: untouched and held; table at the start, stopped 9 cm short, no_contact;
    table later at 1 cm (held) and 6 cm (slipped); unreachable (no approach at all)."""
    rows = [({"first_touch": None, "approach_pos_error": 0.005}, True, "", "box"),
            ({"first_touch": "environment", "first_touch_s": 0.0, "approach_pos_error": 0.09},
             False, "no_contact", "sphere"),
            ({"first_touch": "environment", "first_touch_s": 0.5, "approach_pos_error": 0.01},
             True, "", "sphere"),
            ({"first_touch": "environment", "first_touch_s": 0.4, "approach_pos_error": 0.06},
             False, "slipped", "cylinder"),
            ({}, False, "unreachable", "box")]
    approach_z = [-1.0, -0.7, -0.95, 0.0, -1.0]  # above, oblique, above, side, above
    return {"diagnosis": np.array([json.dumps(d) for d, *_ in rows]),
            "success": np.array([r[1] for r in rows]), "reason": np.array([r[2] for r in rows]),
            "strategy": np.array([r[3] for r in rows]),
            "candidate_features": np.array(["valid", "approach_z"]),
            "features": np.array([[1.0, z] for z in approach_z], np.float32)}


def test_trials_are_grouped_by_first_touch_and_stop_distance() -> None:
    result = _module().approach_stops(_trials())
    groups = result["groups"]
    assert groups["no touch"]["trials"] == 2  # the unreachable one never touched either
    assert groups["environment at start"] == {
        "trials": 1, "held_rate": 0.0, "median_stop_m": 0.09, "outcomes": {"no_contact": 1},
        "strategies": {"sphere": 1}}
    assert groups["environment later"]["trials"] == 2
    assert groups["environment later"]["held_rate"] == 0.5
    bins = [(r["trials"], r["held_rate"]) for r in result["by_stop_distance"]["all"]]
    assert bins == [(2, 1.0), (0, None), (1, 0.0), (1, 0.0)]  # the unreachable has no distance
    sphere = [(r["trials"], r["held_rate"]) for r in result["by_stop_distance"]["sphere"]]
    assert sphere == [(1, 1.0), (0, None), (0, None), (1, 0.0)]
    by_approach = {k: [(r["trials"], r["held_rate"]) for r in rows]
                   for k, rows in result["by_approach"].items()}
    assert by_approach == {"box": [(2, 0.5), (0, None), (0, None)],
                           "cylinder": [(0, None), (0, None), (1, 0.0)],
                           "sphere": [(1, 1.0), (1, 0.0), (0, None)]}


def test_a_folder_that_is_no_collection_is_a_one_line_error(tmp_path: Path, capsys) -> None:
    assert _module().main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and err.count("\n") == 1
