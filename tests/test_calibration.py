"""The threshold calibration: its counts against hand-computed ones on a synthetic collection."""

from __future__ import annotations

import numpy as np
import pytest

from shapegrasp_env.evaluation import calibration
from shapegrasp_env.evaluation.collection import load_collection
from tests.synthetic_collection import write_collection


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    data = dict(load_collection(write_collection(tmp_path_factory.mktemp("cal"), n_episodes=30)))
    # every pre-grasp approached straight down: the descriptor's approach rule keeps them all,
    # so the threshold alone decides what it executes
    column = list(data["candidate_features"]).index("approach_z")
    for key in ("features", "table_features"):
        data[key] = data[key].copy()
        data[key][..., column] = -1.0
    return data


def test_candidate_precision_recall_counts_rows_above_t(data):
    curve = calibration.candidate_curve(data, grid=(0.0, 0.6))
    descriptor = np.isin(data["strategy"], ("sphere", "cylinder", "box", "disk"))
    score, held = data["score"][descriptor], data["success"][descriptor]
    at = {p["threshold"]: p for p in curve["rows"]["pooled"]}
    assert at[0.0]["predicted"] == descriptor.sum() and at[0.0]["recall"] == 1.0
    assert at[0.6]["predicted"] == int((score >= 0.6).sum())
    assert at[0.6]["held"] == int((held & (score >= 0.6)).sum())
    assert at[0.6]["precision"] == pytest.approx(at[0.6]["held"] / at[0.6]["predicted"])
    assert curve["n_tables"] == len(np.unique(data["table"][descriptor]))


def test_policy_curve_at_zero_executes_the_best_descriptor_slot_of_the_first_table(data):
    # t = 0: the first table's best descriptor slot decides every episode; t = 1: no score
    # (uniform in [0, 1)) passes, so no grasp is made
    by_table: dict[int, tuple[float, bool]] = {}
    for t, s, sc, ok in zip(data["table"], data["strategy"], data["score"], data["success"],
                            strict=True):
        if s != "centroid" and (t not in by_table or sc > by_table[t][0]):
            by_table[int(t)] = (float(sc), bool(ok))
    starts = data["episode_table_start"]
    expected = sum(by_table[int(t)][1] for t in starts if int(t) in by_table)
    zero, one = calibration.policy_curve(data, grid=(0.0, 1.0), n_boot=200)
    assert zero["successes"] == expected
    assert one["successes"] == 0 and one["grasps"] == 0
    assert zero["over_objects95"][0] <= zero["success_rate"] <= zero["over_objects95"][1]


def test_choose_threshold_takes_the_best_and_breaks_ties_towards_the_prior():
    curve = [{"threshold": t, "successes": n} for t, n in
             [(0.3, 10), (0.4, 12), (0.45, 12), (0.6, 12), (0.7, 9)]]
    assert calibration.choose_threshold(curve) == 0.45
    assert calibration.choose_threshold(curve, prior=0.65) == 0.6
    with pytest.raises(ValueError):
        calibration.choose_threshold([])


def test_cli_writes_json_and_figure(data, tmp_path):
    folder = write_collection(tmp_path / "c", n_episodes=12)
    assert calibration.main(["--data", str(folder), "--out", str(tmp_path / "o")]) == 0
    assert (tmp_path / "o" / "calibration.json").exists()
    assert (tmp_path / "o" / "calibration.png").stat().st_size > 1000
    assert calibration.main(["--data", str(tmp_path / "nothing"), "--out", str(tmp_path)]) == 2
