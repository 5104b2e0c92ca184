"""README's results block: recomputed from records, and the committed README matches them."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import pytest

from shapegrasp_env.evaluation import readme_results as rr
from shapegrasp_env.evaluation.reproduce import STRATEGIES_A, STRATEGIES_B

ROOT = Path(__file__).resolve().parents[1]


def _write_run(folder: Path, outcomes: list[bool], predicted: list[bool] | None = None,
               objects: list[str] | None = None, threshold: float = 0.5) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    predicted = predicted or [True] * len(outcomes)
    objects = objects or [f"o{i % 2}" for i in range(len(outcomes))]
    records = [{"index": i, "seed": 100 + i, "objects": [objects[i]], "success": ok,
                "successes": int(ok), "predicted": pred,
                "decisions": [{"kind": "grasp", "success": ok}] if pred else []}
               for i, (ok, pred) in enumerate(zip(outcomes, predicted, strict=True))]
    with gzip.open(folder / "episodes.jsonl.gz", "wt") as f:
        f.writelines(json.dumps(r) + "\n" for r in records)
    (folder / "run.json").write_text(json.dumps({"run": {"threshold": threshold}}))


@pytest.fixture()
def root(tmp_path: Path) -> Path:
    runs = {"learned": [True, True, True, False], "descriptor": [True, False, False, False],
            "descriptor_paper": [False, False, True, False],
            "centroid": [False, False, False, True]}
    for s in rr.OBJECT_SETS:
        for policy, outcomes in runs.items():
            _write_run(tmp_path / "current" / f"{s.key}_{policy}", outcomes, threshold=0.45)
    base = tmp_path / "reproduce_current"
    for s in STRATEGIES_A:
        _write_run(base / "A_tripod" / s, [True, False, False], [True, True, False])
    for s in STRATEGIES_B:
        _write_run(base / "B_table" / s, [True, True, False], [True, True, True])
        _write_run(base / "B_table_no_refine" / s, [False, True, False], [True, True, True])
    _write_run(base / "C_clutter" / "descriptor", [False, True])
    return tmp_path


def test_policy_rows_count_the_records_and_pair_them_by_seed(root: Path):
    lines = rr.policy_table(root)
    learned = next(line for line in lines if "| named (38) | learned" in line)
    assert "| 3/4 | 75.0 % |" in learned
    # learned holds seeds 100-102, descriptor 100: 2 only-learned, 0 only-descriptor
    assert "+50.0, p = 0.5 (2 / 0)" in learned
    centroid = next(line for line in lines if "| named (38) | centroid" in line)
    assert "+0.0, p = 1 (1 / 1)" in centroid
    assert any("descriptor (the paper's policy with the approach rule" in line
               and "threshold 0.45 | 1/4 | 25.0 % |" in line
               for line in lines)
    paper = next(line for line in lines if "| named (38) | descriptor, the paper's rule" in line)
    assert "+0.0, p = 1 (1 / 1)" in paper  # seed 102 only for it, 100 only for the rule



def test_runs_on_other_seeds_are_refused(root: Path):
    folder = root / "current" / "named_centroid"
    _write_run(folder, [False, False, False])  # seeds 100-102 only: not the others' 100-103
    with pytest.raises(ValueError, match="same seeds"):
        rr.policy_table(root)


def test_experiment_rows_give_success_when_predicted(root: Path):
    lines, grasped, n_objects = rr.experiment_table(root / "reproduce_current" / "A_tripod",
                                                    STRATEGIES_A)
    assert any(line.startswith("| sphere | 3 | 2 | 1 | 50.0 % |") for line in lines)
    assert grasped == {"o0"} and n_objects == 2
    ablation = rr.ablation_lines(root / "reproduce_current" / "B_table",
                                 root / "reproduce_current" / "B_table_no_refine", STRATEGIES_B)
    assert "| sphere | 2 / 1 | 1 | 0 | 1 |" in ablation


def test_write_then_check_round_trips_and_check_sees_a_changed_record(root: Path, tmp_path: Path):
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{rr.BEGIN}\nold\n{rr.END}\nrest\n")
    assert rr.main(["--root", str(root), "--write", str(readme)]) == 0
    text = readme.read_text()
    assert text.startswith("intro\n") and text.endswith(f"{rr.END}\nrest\n")
    assert rr.main(["--root", str(root), "--check", str(readme)]) == 0
    _write_run(root / "current" / "named_learned", [True, True, True, True])
    assert rr.main(["--root", str(root), "--check", str(readme)]) == 1
    readme.write_text("no markers\n")
    assert rr.main(["--root", str(root), "--write", str(readme)]) == 2



def test_the_readme_block_matches_the_committed_records():
    readme = ROOT / "README.md"
    assert rr.main(["--check", str(readme)]) == 0, (
        "README's results block differs from docs/evaluation_results: "
        "python scripts/results_tables.py --write README.md")
