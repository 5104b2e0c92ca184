"""Per-class behaviour of a policy, counted from records."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

from shapegrasp_env.evaluation import behaviour


def _record(obj: str, decisions: list[dict], success: bool) -> dict:
    return {"index": 0, "objects": [obj], "decisions": decisions, "success": success}


GRASP = {"kind": "grasp", "strategy": "sphere", "success": True}
MOVE = {"kind": "next_viewpoint"}


def test_shape_class_reads_generated_names_only():
    assert behaviour.shape_class("gen1_0008_round_ball_hollow_plastic") == "round"
    assert behaviour.shape_class("soda_can") == "other"


def test_behaviour_counts_the_executed_strategy_and_moves():
    records = [
        _record("gen1_0008_round_ball_hollow_plastic", [MOVE, GRASP], True),
        _record("gen1_0009_round_ball_foam", [{**GRASP, "strategy": "box", "success": False}],
                False),
        _record("gen1_0003_thin_disk_hollow_plastic", [MOVE, MOVE], False),
        {"index": 3, "objects": ["x"], "error": "Boom"},
    ]
    cells = behaviour.behaviour(records)
    assert set(cells) == {"round", "thin"}
    assert cells["round"]["episodes"] == 2 and cells["round"]["successes"] == 1
    assert cells["round"]["chosen"] == {"sphere": 1, "box": 1}
    assert cells["round"]["held"]["sphere"] == 1 and cells["round"]["held"]["box"] == 0
    assert cells["round"]["episodes_moved_on"] == 1
    assert cells["thin"]["chosen"][behaviour.NO_GRASP] == 1 and cells["thin"]["moved_on"] == 2


def test_cli_draws_two_runs(tmp_path: Path):
    for name in ("learned", "descriptor"):
        folder = tmp_path / name
        folder.mkdir()
        with gzip.open(folder / "episodes.jsonl.gz", "wt") as f:
            f.write(json.dumps(_record("gen1_0008_round_ball_x", [GRASP], True)) + "\n")
    out = tmp_path / "fig.png"
    assert behaviour.main([str(tmp_path / "learned"), f"D={tmp_path / 'descriptor'}",
                           "--out", str(out)]) == 0
    assert out.stat().st_size > 1000
    assert behaviour.main([str(tmp_path / "missing"), "--out", str(out)]) == 2
