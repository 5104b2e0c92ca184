"""scripts/trial_changes.py: what a change changes, trial by trial, between two collections."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from script_module import load_script
from synthetic_collection import write_collection

from shapegrasp_env.evaluation import collection

trial_changes = load_script("trial_changes")


def _edit_shard(folder: Path, index: int, **changes) -> None:
    path = collection.shard_path(folder, index)
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    for key, (row, value) in changes.items():
        arrays[key] = arrays[key].copy()
        arrays[key][row] = value
    path.unlink()
    collection.write_shard(folder, index, arrays)


def test_identical_collections_change_nothing(tmp_path):
    a = write_collection(tmp_path / "a", n_episodes=6)
    b = write_collection(tmp_path / "b", n_episodes=6)
    result = trial_changes.compare(a, b)
    assert result["changed"] == [] and result["tables_changed"] == 0
    assert result["totals_before"] == result["totals_after"]
    assert all(t["before"] == t["after"] for t in result["transitions"])


def test_one_changed_outcome_is_listed_and_an_other_candidate_is_not_matched(tmp_path):
    a = write_collection(tmp_path / "a", n_episodes=6)
    b = write_collection(tmp_path / "b", n_episodes=6)
    data = collection.load_collection(a)
    rows = np.flatnonzero(data["episode"] == 2)
    held = [r for r in rows if data["success"][r]]
    assert held
    local = held[0] - rows[0]
    _edit_shard(b, 2, success=(local, False), reason=(local, "collision"))
    _edit_shard(b, 3, features=(0, np.zeros(data["features"].shape[1], np.float32)))
    result = trial_changes.compare(a, b)
    assert result["changed"] == [{
        "episode": 2, "step": int(data["step"][held[0]]), "slot": int(data["slot"][held[0]]),
        "object": str(data["object"][held[0]]), "strategy": str(data["strategy"][held[0]]),
        "before": "held", "after": "collision"}]
    matched = sum(t["n"] for t in result["transitions"])
    assert matched == len(data["slot"]) - 1  # the edited candidate of episode 3 is not matched
    assert result["totals_after"]["outcomes"]["collision"] == 1
    assert "held" in trial_changes.render(result, list_changes=True)


def test_rows_name_their_episode_object_in_full(tmp_path):
    """load_collection's per-row object names (the comparison lists them) are whole names."""
    data = collection.load_collection(write_collection(tmp_path / "a", n_episodes=4))
    position = {int(e): i for i, e in enumerate(data["episode_index"])}
    expected = [str(data["episode_object"][position[int(e)]]) for e in data["episode"]]
    assert data["object"].tolist() == expected
    assert all(name.startswith("obj_") for name in expected)


def test_a_folder_that_is_no_collection_is_one_error_line(tmp_path, capsys):
    a = write_collection(tmp_path / "a", n_episodes=2)
    assert trial_changes.main([str(a), str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and err.count("\n") == 1


if __name__ == "__main__":
    pytest.main([__file__])
