"""Counterfactual trial collections: labels equal env.step, deterministic, resumable, readable."""

from __future__ import annotations

import csv
import gzip
import json
import shutil

import gymnasium as gym
import numpy as np
import pytest
from script_module import load_script

from shapegrasp_env.evaluation import collection
from shapegrasp_env.evaluation.collect_cli import CollectSpec, collect_main, run_collection
from shapegrasp_env.evaluation.probe_summary import export_trials, summarize
from shapegrasp_env.evaluation.stats import mcnemar_exact

ENV_ID = "shapegrasp_env:ShapeGrasp-Table-v0"
# the fast observation, a 1 s hold and two viewpoints: the same physics, quicker
KWARGS = {"fast": True, "hold_s": 1.0, "n_viewpoints": 2}
SPEC = CollectSpec("table", KWARGS, seed=1, episodes=2)


@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    out = tmp_path_factory.mktemp("collection")
    run_collection(SPEC, out, progress=False)
    return out, collection.load_collection(out)


def test_tables_rows_and_links_are_consistent(collected) -> None:
    _, data = collected
    k = data["table_features"].shape[1]
    assert list(data["episode_index"]) == [0, 1] and list(data["episode_seed"]) == [1, 2]
    assert list(data["episode_n_tables"]) == [2, 2]
    assert list(data["table_next"]) == [1, -1, 3, -1]
    np.testing.assert_array_equal(data["table_n_rows"], data["table_mask"][:, :k].sum(1))
    np.testing.assert_array_equal(data["features"],
                                  data["table_features"][data["table"], data["slot"]])
    score = list(data["candidate_features"]).index("score")
    np.testing.assert_array_equal(data["score"], data["features"][:, score])
    assert set(data["reason"][data["success"]]) == {""}
    assert data["success"].any() and not data["success"].all()
    assert (data["table_state_size"] > 0).all()
    for r0, n in zip(data["table_row_start"], data["table_n_rows"], strict=True):
        assert len(set(data["table"][r0 : r0 + n])) == 1


def test_a_collected_label_at_the_second_viewpoint_equals_env_step(collected) -> None:
    _, data = collected
    rows = np.flatnonzero(data["step"] == 1)
    row = rows[np.argmax(data["success"][rows])]  # a held one if there is one
    with gym.make(ENV_ID, **KWARGS) as env:
        env.reset(seed=int(data["seed"][row]))
        obs, *_ = env.step(env.unwrapped.next_viewpoint_action)
        np.testing.assert_array_equal(obs["candidates"], data["table_features"][data["table"][row]])
        _, _, _, _, info = env.step(int(data["slot"][row]))
    out = info["outcome"]
    assert out["success"] == data["success"][row]
    assert (out["reason"] or "") == data["reason"][row]
    assert out["lift_height"] == data["lift_height"][row]


def test_a_killed_and_resumed_collection_equals_one_run(collected, tmp_path) -> None:
    _, whole = collected
    out = tmp_path / "resumed"
    run_collection(CollectSpec("table", KWARGS, seed=1, episodes=1), out, progress=False)
    # a write torn by a kill leaves only a temporary file, which is neither loaded nor counted
    (out / "shards" / ".ep_000001.123.tmp.npz").write_bytes(b"torn")
    assert collection.done_episodes(out) == {0}
    timing = run_collection(SPEC, out, progress=False)
    assert timing["episodes_run"] == 1
    assert run_collection(SPEC, out, progress=False)["episodes_run"] == 0
    again = collection.load_collection(out)
    assert again.keys() == whole.keys()
    for key in whole:
        np.testing.assert_array_equal(again[key], whole[key], err_msg=key)
    run = json.loads((out / "run.json").read_text())
    assert run["episodes"] == 2 and run["provenance"]["git"]
    assert run["resolved_config"]["n_viewpoints"] == 2


def test_a_damaged_shard_is_named_with_the_way_to_collect_it_again(collected,
                                                                   tmp_path) -> None:
    """A shard cut short or overwritten after it was written (a bad copy, a full disk) is a
    ValueError naming the file, the episode and the remedy, not zipfile's bare BadZipFile."""
    out, _ = collected
    copy = tmp_path / "damaged"
    shutil.copytree(out, copy)
    shard = collection.shard_path(copy, 1)
    for damage in (shard.read_bytes()[:200], b"not a zip file"):
        shard.write_bytes(damage)
        with pytest.raises(ValueError, match=r"ep_000001\.npz is not a readable shard.*"
                                             r"collect episode 1 again"):
            collection.load_collection(copy)
    shard.unlink()  # what the message says: the rerun collects that episode again
    assert collection.done_episodes(copy) == {0}


def test_ceiling_report_counts_what_the_collection_says(collected, tmp_path) -> None:
    """scripts/ceiling.py: the ceiling is "some recorded trial of the episode held" (counted
    here straight from the rows), no policy exceeds it, every failure under it is sorted into
    exactly one kind, and the comparison with evaluation records finds a flipped record."""
    import argparse

    ceiling = load_script("ceiling")
    out, data = collected
    held_in = {int(data["table_episode"][t]) for t, ok in zip(data["table"], data["success"],
                                                               strict=True) if ok}
    args = argparse.Namespace(data=str(out), records=None, model=None,
                              csv=str(tmp_path / "episodes.csv"))
    result = ceiling.analyse(args)
    assert result["ceiling"]["k"] == len(held_in)
    assert result["first_view_oracle"]["k"] <= result["ceiling"]["k"]
    for entry in result["policies"].values():
        assert entry["k"] <= result["ceiling"]["k"]
        assert sum(entry["misses_below_ceiling"].values()) == result["ceiling"]["k"] - entry["k"]
    k_descriptor = result["policies"]["descriptor"]["k"]
    for name in ("learned", "centroid"):  # paired with the descriptor on the same episodes
        entry = result["policies"][name]
        pair = entry["vs_descriptor"]
        assert pair["only_this"] - pair["only_descriptor"] == entry["k"] - k_descriptor
        assert pair["mcnemar_p"] == mcnemar_exact(pair["only_this"], pair["only_descriptor"])
    with open(tmp_path / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["seed"]) for r in rows] == list(data["episode_seed"])
    for name in ceiling.POLICIES:  # records equal to the replay, but the first one flipped
        folder = tmp_path / f"run_{name}"
        folder.mkdir()
        with gzip.open(folder / "episodes.jsonl.gz", "wt") as f:
            for k, r in enumerate(rows):
                won = bool(int(r[name])) != (k == 0)
                f.write(json.dumps({"seed": int(r["seed"]), "success": won}) + "\n")
    args.records, args.csv = str(tmp_path / "run"), None
    for entry in ceiling.analyse(args)["policies"].values():
        assert entry["records"]["episodes_agreeing"] == len(rows) - 1
    # the figure of ceiling.py's results; a file that is not one is a usage error
    figure = load_script("ceiling_figure")
    (tmp_path / "set.json").write_text(json.dumps(result))
    (tmp_path / "other.json").write_text(json.dumps({"ceiling": result["ceiling"]}))
    png = tmp_path / "ceiling.png"
    assert figure.main([str(png), f"set={tmp_path / 'set.json'}"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert figure.main([str(png), f"set={tmp_path / 'other.json'}"]) == 2


def test_two_worker_processes_collect_the_same_arrays(collected, tmp_path) -> None:
    _, whole = collected
    out = tmp_path / "parallel"
    assert run_collection(SPEC, out, workers=2, progress=False)["episodes_run"] == 2
    again = collection.load_collection(out)
    for key in whole:
        np.testing.assert_array_equal(again[key], whole[key], err_msg=key)


def test_probe_summary_counts_the_first_tables(collected) -> None:
    out, data = collected
    summary = summarize(out)
    first = np.isin(data["table"], data["episode_table_start"])
    fv = summary["first_view"]
    assert fv["trials"] == first.sum() and fv["held"] == data["success"][first].sum()
    assert fv["held"] + sum(fv["reasons"].values()) == fv["trials"]
    oracle = [data["success"][data["table"] == t].any() for t in data["episode_table_start"]]
    assert fv["oracle"]["k"] == sum(oracle)
    # the descriptor's replayed grasp is the recorded trial of the slot it picks
    for ep in summary["per_episode"]:
        choice = ep["descriptor"]
        if isinstance(choice, dict):
            hit = (data["episode"] == ep["index"]) & (data["slot"] == choice["slot"]) & (
                data["viewpoint"] == choice["viewpoint"])
            assert data["success"][hit].tolist() == [choice["success"]]
    assert summary["all_viewpoints"]["tables"] == 4


def test_exported_trials_are_the_collection_rows(collected, tmp_path) -> None:
    out, data = collected
    path = export_trials(out, tmp_path / "trials.csv.gz")
    with gzip.open(path, "rt") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == data["slot"].size
    assert [int(r["success"]) for r in rows] == data["success"].astype(int).tolist()
    assert [r["reason"] for r in rows] == data["reason"].tolist()
    assert export_trials(out, tmp_path / "again.csv.gz").read_bytes() == path.read_bytes()


def test_cli_errors_are_one_line_and_other_settings_are_refused(collected, tmp_path,
                                                                capsys) -> None:
    out, _ = collected
    base = ["--scenario", "table", "--seed", "1", "--fast", "--no-progress"]
    with pytest.raises(SystemExit) as exit_info:  # argparse's usage error, as evaluate.py's
        collect_main([*base, "--episodes", "0", "--out", str(tmp_path / "a")])
    assert exit_info.value.code == 2
    assert "--episodes: must be >= 1" in capsys.readouterr().err
    assert collect_main([*base, "--episodes", "2", "--out", str(out)]) == 2  # other kwargs
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "other settings" in err and "\n" not in err
    with pytest.raises(SystemExit):
        collect_main([*base, "--episodes", "1", "--out", str(tmp_path / "b"),
                      "--scenario", "clutter"])
    with pytest.raises(FileNotFoundError, match="no run.json"):
        collection.load_collection(tmp_path)
