"""The paired exact McNemar test and the bootstrap over objects, against independent truths."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats

from shapegrasp_env.evaluation import compare
from shapegrasp_env.evaluation.records import compress_records, load_run_records
from shapegrasp_env.evaluation.stats import bootstrap_over_clusters, mcnemar_exact, wilson
from shapegrasp_env.evaluation.summary import object_clusters


@pytest.mark.parametrize("only_a, only_b", [(20, 22), (3, 15), (0, 7), (12, 1), (5, 5)])
def test_mcnemar_exact_is_the_two_sided_binomial_test_of_the_discordant_pairs(only_a, only_b):
    expected = stats.binomtest(only_a, only_a + only_b, 0.5).pvalue
    assert mcnemar_exact(only_a, only_b) == pytest.approx(expected, rel=1e-12)


def test_mcnemar_without_discordant_pairs_is_no_evidence():
    assert mcnemar_exact(0, 0) == 1.0
    with pytest.raises(ValueError):
        mcnemar_exact(-1, 3)


def test_bootstrap_over_objects_is_wider_than_wilson_when_objects_decide_the_outcome():
    # 10 objects x 20 episodes each; half the objects always succeed, half never: the
    # episodes are 200 draws only in name, there are 10 independent units.
    clustered = [(20, 20)] * 5 + [(0, 20)] * 5
    lo, hi = bootstrap_over_clusters(clustered, seed=1)
    w_lo, w_hi = wilson(100, 200)
    assert lo < 0.5 < hi
    assert hi - lo > 2.0 * (w_hi - w_lo)


def test_bootstrap_matches_wilson_roughly_when_every_episode_is_its_own_object():
    rng = np.random.default_rng(3)
    outcomes = rng.random(400) < 0.6
    lo, hi = bootstrap_over_clusters([(int(o), 1) for o in outcomes], seed=2)
    w_lo, w_hi = wilson(int(outcomes.sum()), 400)
    assert lo == pytest.approx(w_lo, abs=0.02) and hi == pytest.approx(w_hi, abs=0.02)


def _record(index, seed, obj, success):
    return {"index": index, "seed": seed, "objects": [obj], "success": success,
            "decisions": [], "end": "grasp"}


def test_object_clusters_pool_the_episodes_of_each_object():
    recs = [_record(0, 0, "a", True), _record(1, 1, "a", False), _record(2, 2, "b", True)]
    assert sorted(object_clusters(recs)) == [(1, 1), (1, 2)]


def test_compressed_records_load_like_the_plain_ones(tmp_path):
    recs = [_record(i, 10 + i, "ab"[i % 2], i % 3 == 0) for i in range(7)]
    (tmp_path / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    packed = compress_records(tmp_path)
    first = packed.read_bytes()
    (tmp_path / "episodes.jsonl").unlink()
    assert load_run_records(tmp_path) == recs
    (tmp_path / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    assert compress_records(tmp_path).read_bytes() == first  # reproducible bytes


def test_paired_counts_use_only_seeds_both_runs_finished():
    a = [_record(0, 0, "x", True), _record(1, 1, "x", True), _record(2, 2, "x", False),
         {"index": 3, "seed": 3, "error": "boom"}]
    b = [_record(0, 0, "x", False), _record(1, 1, "x", True), _record(2, 2, "x", False),
         _record(3, 3, "x", True)]
    c = compare.paired(a, b)
    assert (c["pairs"], c["both"], c["only_a"], c["only_b"], c["neither"]) == (3, 1, 1, 0, 1)
    assert c["mcnemar_p"] == 1.0


def _run_dir(path, policy, outcomes, **settings):
    """A minimal evaluation folder: results.json and the per-episode records."""
    recs = [_record(i, i, "ab"[i % 2], ok) for i, ok in enumerate(outcomes)]
    path.mkdir()
    (path / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    n, k = len(recs), sum(outcomes)
    (path / "results.json").write_text(json.dumps({
        "scenario": "table", "policy": policy, "seeds": list(range(n)), "episodes": n,
        "successes": k, "success_rate": k / n, "ci95": list(wilson(k, n)), "grasp_attempts": n,
        "grasp_success_rate": k / n, "errors": 0, **settings}))
    return path


def test_comparison_tells_runs_of_one_policy_apart(tmp_path):
    rule = _run_dir(tmp_path / "rule", "descriptor", [True, True, False, True])
    paper = _run_dir(tmp_path / "paper", "descriptor", [True, False, False, False],
                     max_tilt_deg=180.0)
    again = _run_dir(tmp_path / "again", "descriptor", [False, False, False, True],
                     max_tilt_deg=18.0)  # the table's default rule, as runs now record it
    results = compare.compare([rule, paper, again], tmp_path / "out")
    assert list(results) == ["descriptor", "descriptor (max tilt 180 deg)",
                             "descriptor (again)"]
    pairs = json.loads((tmp_path / "out" / "comparison.json").read_text())["paired"]
    first = pairs["descriptor vs descriptor (max tilt 180 deg)"]
    assert (first["both"], first["only_a"], first["only_b"], first["neither"]) == (1, 2, 0, 1)
