"""Statistics of the paper's experiments that fit their designs (issue 15, item 3): intervals
over objects in the experiment reports and the paired exact McNemar test of the ablation."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from shapegrasp_env.evaluation import reproduce
from shapegrasp_env.evaluation.stats import mcnemar_exact, wilson


def _runs(outcomes: dict[str, list[bool]]) -> dict:
    """One strategy's run: object name -> per-trial success (every trial predicted)."""
    records, i = [], 0
    for obj, wins in outcomes.items():
        for w in wins:
            records.append({"index": i, "objects": [obj], "predicted": True, "success": w,
                            "decisions": [{"kind": "grasp", "success": w,
                                           "reason": None if w else "slipped"}]})
            i += 1
    n, s = len(records), sum(r["success"] for r in records)
    results = {"episodes": n, "predicted": n, "successes": s, "errors": 0,
               "failure_reasons": {}, "env_kwargs": {}}
    return {"sphere": (results, records)}


def test_report_interval_over_objects_is_wider_than_wilson_when_objects_decide(
        tmp_path: Path) -> None:
    # four objects, each either always grasped or never: trials within an object agree
    runs = _runs({"a": [True] * 5, "b": [True] * 5, "c": [False] * 5, "d": [False] * 5})
    opts = reproduce.ReproduceOptions(out=tmp_path)
    summary = reproduce._strategy_report(tmp_path, "B", "t", ["a", "b", "c", "d"], runs, opts,
                                         "p")
    row = summary["strategies"][0]
    lo_w, hi_w = wilson(10, 20)
    lo_o, hi_o = row["ci95_objects_given_predicted"]
    assert row["ci95_given_predicted"] == pytest.approx([lo_w, hi_w])
    assert hi_o - lo_o > 1.5 * (hi_w - lo_w)
    outcomes = summary["outcomes"]["sphere"]
    assert outcomes["0"] is True and outcomes["19"] is False
    assert "95 % over objects" in (tmp_path / "report.md").read_text()


def test_ablation_is_paired_by_trial_with_an_exact_mcnemar_p(tmp_path: Path) -> None:
    with_r = {"outcomes": {"sphere": {"0": True, "1": True, "2": True, "3": False},
                           "box": {"0": True, "1": False}}, "strategies": []}
    without = {"outcomes": {"sphere": {"0": False, "1": False, "2": True, "3": False},
                            "box": {"0": True, "1": False}}, "strategies": []}
    paired = reproduce.paired_ablation(with_r["outcomes"], without["outcomes"])
    assert paired["sphere"] == {"pairs": 4, "both": 1, "only_a": 2, "only_b": 0, "neither": 1,
                                "mcnemar_p": mcnemar_exact(2, 0)}
    assert paired["all"]["pairs"] == 6 and paired["all"]["only_a"] == 2
    reproduce.ablation_report(tmp_path, with_r, without)
    assert json.loads((tmp_path / "ablation_refinement.json").read_text()) == paired
    assert "McNemar" in (tmp_path / "ablation_refinement.md").read_text()
