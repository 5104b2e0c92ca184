"""reproduce_paper.py: the paper's protocol (counts, seeds, objects) and the reports."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest

from shapegrasp_env.evaluation.reproduce import (
    STRATEGIES_A,
    STRATEGIES_B,
    TABLE_OBJECTS,
    TRIPOD_OBJECTS,
    ReproduceOptions,
    reproduce,
    specs_a,
    specs_b,
)
from shapegrasp_env.evaluation.reproduce_cli import main
from shapegrasp_env.sim.objects import named_objects


def test_the_object_choices_are_named_distinct_and_sized_as_in_the_paper() -> None:
    names = set(named_objects())
    assert len(set(TRIPOD_OBJECTS)) == len(TRIPOD_OBJECTS) == 21
    assert len(set(TABLE_OBJECTS)) == len(TABLE_OBJECTS) == 23
    assert set(TRIPOD_OBJECTS) <= names and set(TABLE_OBJECTS) <= names
    # the objects the paper's discussion of Fig. 8 names
    assert {"globe", "wizard_figurine", "tape_roll_flat"} <= set(TABLE_OBJECTS)


def test_experiment_a_protocol_21_objects_x_5_orientations() -> None:
    specs = specs_a(TRIPOD_OBJECTS, 5, seed=0)
    assert len(specs) == 105 and len(STRATEGIES_A) == 5
    assert len({s.seed for s in specs}) == 105  # five different orientations per object
    assert Counter(s.options["object"] for s in specs) == {o: 5 for o in TRIPOD_OBJECTS}
    assert all(s.options["viewpoint"] == 0 and s.options["placement"] == "random"
               for s in specs)
    assert sorted(s.index for s in specs) == list(range(105))


def test_experiment_b_protocol_460_trials_same_pose_for_all_viewpoints() -> None:
    specs = specs_b(TABLE_OBJECTS, 5, seed=0)
    assert len(specs) * len(STRATEGIES_B) == 460
    for obj in TABLE_OBJECTS:
        mine = [s for s in specs if s.options["object"] == obj]
        assert sorted(s.options["viewpoint"] for s in mine) == [0, 1, 2, 3, 4]
        assert len({s.seed for s in mine}) == 1  # one pose, seen from five viewpoints


def test_quick_experiment_a_writes_reports_consistent_with_its_runs(tmp_path: Path) -> None:
    summary = reproduce(ReproduceOptions(out=tmp_path, experiments=("A",), quick=True,
                                         fast=True, hold_s=1.0, progress=False))["A"]
    folder = tmp_path / "A_tripod"
    report = (folder / "report.md").read_text()
    assert "Objects no strategy grasped" in report and "The paper" in report
    assert (folder / "figures" / "fig_strategies.png").stat().st_size > 5000
    assert [t["strategy"] for t in summary["strategies"]] == list(STRATEGIES_A)
    grasped = set()
    for t in summary["strategies"]:
        run = json.loads((folder / t["strategy"] / "results.json").read_text())
        assert (t["trials"], t["successes"], t["predicted"]) == (
            run["episodes"], run["successes"], run["predicted"])
        assert t["successes"] <= t["predicted"] <= t["trials"] == len(summary["objects"])
        grasped |= set(o for o, v in run["per_object"].items() if v["successes"])
    assert set(summary["never_grasped"]) == set(summary["objects"]) - grasped
    objects = json.loads((tmp_path / "objects.json").read_text())
    assert objects["A_tripod"] == summary["objects"]


@pytest.mark.slow
def test_quick_reproduction_of_all_experiments_runs(tmp_path: Path) -> None:
    assert main(["--out", str(tmp_path), "--quick", "--fast", "--hold-s", "1", "--workers",
                 "2", "--no-progress"]) == 0
    for sub in ("A_tripod", "B_table", "B_table_no_refine", "C_clutter"):
        assert (tmp_path / sub / "report.md").exists()
    assert "without" in (tmp_path / "ablation_refinement.md").read_text()


def test_clutter_takes_the_descriptor_approach_rule_from_the_command_line(tmp_path: Path) -> None:
    common = ["--experiments", "C", "--quick", "--fast", "--hold-s", "1", "--no-progress"]
    assert main(["--out", str(tmp_path / "rule"), *common]) == 0
    assert main(["--out", str(tmp_path / "paper"), *common, "--max-tilt-deg", "180"]) == 0
    for name, rule in (("rule", 18.0), ("paper", 180.0)):
        run = json.loads((tmp_path / name / "C_clutter" / "descriptor" / "run.json").read_text())
        assert run["run"]["max_tilt_deg"] == rule
        results = tmp_path / name / "C_clutter" / "descriptor" / "results.json"
        assert json.loads(results.read_text())["max_tilt_deg"] == rule
