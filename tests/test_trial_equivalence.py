"""``scripts/trial_equivalence.py``: a recorded trial set replays bit for bit, and replays under
another trial protocol (``--trial KEY=VALUE``), solver option (``--option KEY=VALUE``) or hand
setting (``--hand KEY=VALUE``) for what it changes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from script_module import load_script


def _module():
    return load_script("trial_equivalence")


@pytest.fixture(scope="module")
def trial_set(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("trialset")
    assert _module().main(["record", "--out", str(out), "--episodes", "1", "--seed", "3",
                           "--objects", "soda_can"]) == 0
    return out


def _run(trial_set: Path, out: Path, *extra: str) -> dict:
    assert _module().main(["run", "--set", str(trial_set), "--out", str(out), "--limit", "1",
                           *extra]) == 0
    with np.load(out) as z:
        return {"outcome": str(z["outcome"][0]), "final": z["final"][0]}


def test_a_replay_is_bitwise_the_same_and_another_protocol_changes_the_trial(
        trial_set: Path, tmp_path: Path) -> None:
    cases = json.loads((trial_set / "cases.json").read_text())
    assert cases and cases[0]["object"].startswith("soda_can")
    first = _run(trial_set, tmp_path / "a.npz")
    again = _run(trial_set, tmp_path / "b.npz")
    assert np.array_equal(first["final"], again["final"], equal_nan=True)
    # the time-switched approach (compliant only for its last 20 %, 1.0 s) ends elsewhere
    timed = _run(trial_set, tmp_path / "c.npz", "--trial", "guarded=false",
                 "--trial", "approach_s=1.0")
    assert not np.array_equal(first["final"], timed["final"], equal_nan=True)
    assert _module().main(["compare", str(tmp_path / "a.npz"), str(tmp_path / "b.npz"),
                           "--bitwise"]) == 0
    # a solver option of the saved model: the scene's impratio 100 back at 10
    softer = _run(trial_set, tmp_path / "d.npz", "--option", "impratio=10")
    assert not np.array_equal(first["final"], softer["final"], equal_nan=True)
    same = _run(trial_set, tmp_path / "e.npz", "--option", "impratio=100")
    assert np.array_equal(first["final"], same["final"], equal_nan=True)
    # a hand controller setting: the clutch slipping on the fingers' own free-motion load
    # (premature breakaway) ends elsewhere; the default value given explicitly changes nothing
    weak = _run(trial_set, tmp_path / "f.npz", "--hand", "breakaway_torque=0.01")
    assert not np.array_equal(first["final"], weak["final"], equal_nan=True)
    default = _run(trial_set, tmp_path / "g.npz", "--hand", "breakaway_torque=0.8")
    assert np.array_equal(first["final"], default["final"], equal_nan=True)


def test_bad_trial_overrides_are_one_line_errors(trial_set: Path, tmp_path: Path,
                                                 capsys) -> None:
    for bad in ("nope=1", "approach_s=abc", "guarded=1", "approach_s=-1", "guard_on=table",
                "approach_s=[1"):
        code = _module().main(["run", "--set", str(trial_set), "--out",
                               str(tmp_path / "x.npz"), "--trial", bad])
        err = capsys.readouterr().err
        assert code == 2 and err.startswith("trial_equivalence:") and err.count("\n") == 1, bad
    for bad in ("nope=1", "breakaway_torque=-1", "breakaway_torque=abc", "stall_margin=1.0"):
        code = _module().main(["run", "--set", str(trial_set), "--out",
                               str(tmp_path / "x.npz"), "--hand", bad])
        err = capsys.readouterr().err
        assert code == 2 and err.startswith("trial_equivalence:") and err.count("\n") == 1, bad
    for bad in ("timestep=0.001", "impratio=0", "noslip_iterations=1.5", "iterations=-1",
                "tolerance=nan", "impratio"):
        code = _module().main(["run", "--set", str(trial_set), "--out",
                               str(tmp_path / "x.npz"), "--option", bad])
        err = capsys.readouterr().err
        assert code == 2 and err.startswith("trial_equivalence:") and err.count("\n") == 1, bad
    assert not (tmp_path / "x.npz").exists()
