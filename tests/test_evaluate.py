"""evaluate.py: the contract's files, numbers that match a recount of the records, resume."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from shapegrasp_env.evaluation import evaluate as evaluate_mod
from shapegrasp_env.evaluation.episodes import EpisodeSpec
from shapegrasp_env.evaluation.evaluate import build_parser, evaluate, main, recount
from shapegrasp_env.evaluation.runner import (
    RunSpec,
    read_records,
    require_resumable,
    run_episodes,
    seeded_specs,
)
from shapegrasp_env.evaluation.stats import wilson

OBJECTS = "tennis_ball,soda_can,tea_box"
EPISODES = 6
BASE = ["--scenario", "table", "--policy", "descriptor", "--objects", OBJECTS, "--episodes",
        str(EPISODES), "--seed", "3", "--fast", "--hold-s", "1", "--no-progress"]
CONTRACT_KEYS = {"scenario", "policy", "episodes", "successes", "success_rate", "ci95",
                 "per_object", "per_strategy"}
VOLATILE = {"wall_s"}  # wall-clock time differs between runs, nothing else may


def strip(record: dict) -> dict:
    return {k: v for k, v in record.items() if k not in VOLATILE}


@pytest.fixture(scope="module")
def full_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("full")
    assert main([*BASE, "--out", str(out)]) == 0
    return out


def test_writes_the_contract_files(full_run: Path) -> None:
    results = json.loads((full_run / "results.json").read_text())
    assert CONTRACT_KEYS <= set(results)
    assert results["scenario"] == "table" and results["policy"] == "descriptor"
    assert results["episodes"] == EPISODES and results["errors"] == 0
    lo, hi = results["ci95"]
    assert 0 <= lo <= results["success_rate"] <= hi <= 1
    for stats in results["per_object"].values():
        assert {"episodes", "successes", "predicted"} <= set(stats)
    assert set(results["per_object"]) <= set(OBJECTS.split(","))
    assert set(results["per_strategy"]) >= {"sphere", "cylinder", "box", "disk", "centroid"}
    report = (full_run / "report.md").read_text()
    assert "95 % Wilson" in report and "descriptor" in report
    figure = full_run / "figures" / "per_object_strategy.png"
    assert figure.stat().st_size > 5000 and figure.read_bytes()[:4] == b"\x89PNG"
    records = read_records(full_run / "episodes.jsonl")
    assert [r["seed"] for r in sorted(records, key=lambda r: r["index"])] == [
        3 + i for i in range(EPISODES)]


def test_numbers_match_a_recount_of_the_episode_records(full_run: Path) -> None:
    results = json.loads((full_run / "results.json").read_text())
    records = read_records(full_run / "episodes.jsonl")
    wins = sum(r["success"] for r in records)
    assert results["successes"] == wins
    assert results["success_rate"] == pytest.approx(wins / len(records))
    assert results["ci95"] == pytest.approx(list(wilson(wins, len(records))), abs=1e-4)
    grasps = [d for r in records for d in r["decisions"] if d["kind"] == "grasp"]
    for s, stats in results["per_strategy"].items():
        mine = [d for d in grasps if d["strategy"] == s]
        assert stats["attempts"] == len(mine)
        assert stats["successes"] == sum(d["success"] for d in mine)
    assert sum(v["episodes"] for v in results["per_object"].values()) == len(records)
    assert sum(v["successes"] for v in results["per_object"].values()) == wins
    assert sum(v["predicted"] for v in results["per_object"].values()) == sum(
        r["predicted"] for r in records)
    # the reward of the env is the truth: a success is a step that paid 1.0
    assert wins == sum(d["reward"] == 1.0 for d in grasps)
    assert {k: v for k, v in recount(full_run).items() if k != "seeds"} == {
        k: results[k] for k in recount(full_run) if k != "seeds"}


def test_interrupt_and_resume_gives_the_uninterrupted_totals(full_run: Path,
                                                             tmp_path: Path) -> None:
    args = build_parser().parse_args([*BASE, "--out", str(tmp_path)])
    run = RunSpec("table", "descriptor", {"fast": True, "objects": tuple(OBJECTS.split(",")),
                                          "hold_s": 1.0})
    assert run.to_dict() == json.loads((full_run / "run.json").read_text())["run"]

    class Interrupt(Exception):
        pass

    def stop_after_two(record: dict) -> None:
        if len(read_records(tmp_path / "episodes.jsonl")) == 2:
            raise Interrupt

    with pytest.raises(Interrupt):
        run_episodes(run, seeded_specs(EPISODES, 3), tmp_path, workers=1, progress=False,
                     on_record=stop_after_two)
    with (tmp_path / "episodes.jsonl").open("a") as f:
        f.write('{"index": 5, "seed": 8, "sce')  # killed in the middle of a write
    assert len(read_records(tmp_path / "episodes.jsonl")) == 2
    with pytest.raises(FileExistsError):
        evaluate(args)  # records exist: refuse to overwrite without --resume
    args.resume, args.workers = True, 2  # resumed in two worker processes
    resumed = evaluate(args)
    full = json.loads((full_run / "results.json").read_text())
    for key in ("episodes", "successes", "success_rate", "ci95", "per_object", "per_strategy",
                "failure_reasons", "seeds"):
        assert resumed[key] == full[key], key
    mine = sorted(read_records(tmp_path / "episodes.jsonl"), key=lambda r: r["index"])
    theirs = sorted(read_records(full_run / "episodes.jsonl"), key=lambda r: r["index"])
    assert [strip(r) for r in mine] == [strip(r) for r in theirs]
    # the resume's provenance differs (command, time) and is added, the settings stay
    saved = json.loads((tmp_path / "run.json").read_text())
    assert saved["run"] == run.to_dict() and len(saved["resumed"]) == 1
    assert saved["resumed"][0]["workers"] == 2 and saved["provenance"]["workers"] == 1


def test_run_json_holds_the_provenance_and_the_resolved_configs(full_run: Path) -> None:
    import gymnasium as gym
    import mujoco
    import numpy as np

    from shapegrasp_env.evaluation.provenance import jsonable

    prov = json.loads((full_run / "run.json").read_text())["provenance"]
    assert prov["command"].startswith("python scripts/evaluate.py --scenario table")
    assert "--out" in prov["command"] and prov["backend"] == "process"
    commit = prov["git"]["commit"]
    assert commit is None or (len(commit) == 40 and isinstance(prov["git"]["dirty"], bool))
    versions = prov["versions"]
    assert versions["mujoco"] == mujoco.__version__ and versions["numpy"] == np.__version__
    assert versions["gymnasium"] == gym.__version__ and versions["python"].count(".") == 2
    assert {"stable-baselines3", "sb3-contrib", "torch"} <= set(versions)
    # the configs are those a worker's env resolves the run's kwargs to
    env = gym.make("shapegrasp_env:ShapeGrasp-Table-v0", fast=True,
                   objects=tuple(OBJECTS.split(",")), hold_s=1.0).unwrapped
    try:
        resolved = jsonable(env.config)
        assert prov["configs"]["perception"] == resolved.pop("perception")
        assert prov["configs"]["env"] == resolved
        assert prov["configs"]["trial"] == jsonable(env._trial_config())
    finally:
        env.close()
    assert prov["configs"]["env"]["hold_s"] == 1.0 and prov["configs"]["env"]["observe_s"] < 3


def test_resume_without_run_json_refuses_and_keeps_the_records(tmp_path: Path, capsys) -> None:
    records = tmp_path / "episodes.jsonl"
    records.write_text('{"index": 0, "seed": 3}\n')
    assert main([*BASE, "--out", str(tmp_path), "--resume"]) == 2
    assert "run.json not found" in capsys.readouterr().err
    assert records.read_text() == '{"index": 0, "seed": 3}\n'
    require_resumable(tmp_path / "new")  # nothing there to lose: a resume starts the run
    assert not (tmp_path / "new").exists()  # a refused resume creates nothing


def test_a_run_whose_episodes_all_errored_exits_1_and_says_so(tmp_path: Path, monkeypatch,
                                                              capsys) -> None:
    def unreachable_viewpoint(episodes: int, seed: int) -> list[EpisodeSpec]:
        return [EpisodeSpec(i, seed + i, {"viewpoint": 99}) for i in range(episodes)]

    monkeypatch.setattr(evaluate_mod, "seeded_specs", unreachable_viewpoint)
    args = [*BASE, "--episodes", "2"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 1
    out, err = capsys.readouterr()
    assert "no episode completed, all 2 errored" in out and "0/0" not in out
    assert "error: 2 of 2 episodes errored" in err and "viewpoint must be in" in err
    assert json.loads((tmp_path / "a" / "results.json").read_text())["errors"] == 2
    assert main([*args, "--max-error-share", "1", "--out", str(tmp_path / "b")]) == 0


@pytest.mark.parametrize("flag,value", [("--hold-s", "nan"), ("--hold-s", "inf"),
                                        ("--hold-s", "-1"), ("--seed", "-1"),
                                        ("--workers", "0"), ("--threshold", "nan"),
                                        ("--max-error-share", "2"), ("--episodes", "x"),
                                        ("--max-tilt-deg", "200"), ("--max-tilt-deg", "nan")])
def test_bad_numbers_are_refused_before_anything_runs(flag: str, value: str, tmp_path: Path,
                                                      capsys) -> None:
    argv = [*BASE, "--out", str(tmp_path / "run"), flag, value]  # the last one counts
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    assert f"error: argument {flag}: " in capsys.readouterr().err.strip().splitlines()[-1]
    assert not (tmp_path / "run").exists()


def test_resume_with_other_settings_is_refused(full_run: Path) -> None:
    args = build_parser().parse_args([*BASE, "--out", str(full_run), "--resume"])
    args.seed = 4
    with pytest.raises(ValueError, match="other episodes"):
        evaluate(args)
    args.seed, args.policy = 3, "box"
    with pytest.raises(ValueError, match="other settings"):
        evaluate(args)


def test_max_tilt_deg_is_a_setting_of_descriptor_runs(full_run: Path, tmp_path: Path,
                                                      capsys) -> None:
    # the scene's default rule is a setting too: a folder of the paper's rule is not resumed
    assert json.loads((full_run / "run.json").read_text())["run"]["max_tilt_deg"] == 18.0
    out = tmp_path / "paper_rule"
    argv = [*BASE, "--episodes", "2", "--max-tilt-deg", "180"]  # the last --episodes counts
    assert main([*argv, "--out", str(out)]) == 0
    assert json.loads((out / "run.json").read_text())["run"]["max_tilt_deg"] == 180.0
    assert json.loads((out / "results.json").read_text())["max_tilt_deg"] == 180.0
    args = build_parser().parse_args([*argv, "--out", str(out), "--resume"])
    args.max_tilt_deg = 18.0  # another rule: the records are not this run's
    with pytest.raises(ValueError, match="other settings"):
        evaluate(args)
    other = tmp_path / "centroid"
    assert main(["--scenario", "table", "--policy", "centroid", "--episodes", "1", "--seed",
                 "0", "--max-tilt-deg", "18", "--out", str(other)]) == 2
    assert "--max-tilt-deg is the descriptor's" in capsys.readouterr().err
    assert not other.exists()


def test_wilson_interval_matches_scipy() -> None:
    stats = pytest.importorskip("scipy.stats")
    for k, n in [(0, 10), (3, 10), (10, 10), (57, 200), (1, 3)]:
        ci = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
        assert wilson(k, n) == pytest.approx((ci.low, ci.high), abs=1e-9)
    with pytest.raises(ValueError):
        wilson(4, 3)


def test_bad_arguments_are_reported(tmp_path: Path, capsys, monkeypatch) -> None:
    import policies

    monkeypatch.setattr(policies, "SHIPPED_MODEL", tmp_path / "no_model_shipped.zip")
    assert main(["--scenario", "table", "--policy", "learned", "--episodes", "1", "--seed",
                 "0", "--out", str(tmp_path)]) == 2
    assert "--model" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--scenario", "kitchen", "--policy", "descriptor", "--episodes", "1", "--seed",
              "0", "--out", str(tmp_path)])


def test_console_table_shows_the_run_totals(full_run: Path) -> None:
    from shapegrasp_env.evaluation.report import console_table

    results = json.loads((full_run / "results.json").read_text())
    table = console_table(results)
    row = next(line for line in table.splitlines() if line.startswith("all episodes"))
    assert row.split()[2:4] == [str(results["episodes"]), str(results["successes"])]
    for strategy, stats in results["per_strategy"].items():
        if stats["attempts"]:
            line = next(x for x in table.splitlines() if x.strip().startswith(f"{strategy} "))
            assert line.split()[2:4] == [str(stats["attempts"]), str(stats["successes"])]


def test_procedural_classes_flag_reaches_the_env_and_bad_lists_are_one_line_errors(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    common = ["--scenario", "table", "--policy", "descriptor", "--episodes", "1", "--seed", "0",
              "--out", str(tmp_path / "run")]  # fmt: skip
    args = build_parser().parse_args(
        [*common, "--procedural", "20", "--procedural-classes", "blob, thin"])
    kwargs = evaluate_mod.env_kwargs_from_args(args)
    assert kwargs["procedural_classes"] == ("blob", "thin") and kwargs["procedural"] == 20
    for extra, says in ((["--procedural", "5", "--procedural-classes", "blob,ball"],
                         "unknown class(es) ['ball']"),
                        (["--procedural-classes", "blob"], "give --procedural N too"),
                        (["--procedural", "5", "--procedural-classes", ","], "is empty")):
        assert main([*common, *extra]) == 2
        err = capsys.readouterr().err
        assert says in err and "Traceback" not in err
    assert not (tmp_path / "run" / "episodes.jsonl").exists()


def test_perception_flags_reach_the_env_from_every_command() -> None:
    """``--warm-start`` and ``--no-refine`` become the env's perception overrides for
    evaluate, collect and probe alike (they share ``env_kwargs_from_args``), and the env
    builds with them; without them no perception override is passed."""
    from shapegrasp_env.envs.config import scenario_config
    from shapegrasp_env.evaluation.collect_cli import build_collect_parser, build_probe_parser
    from shapegrasp_env.evaluation.evaluate import env_kwargs_from_args

    common = ["--scenario", "table", "--episodes", "1", "--seed", "0", "--out", "x"]
    for parser, more in ((build_parser(), ["--policy", "descriptor"]),
                         (build_collect_parser(), []), (build_probe_parser(), [])):
        base = common + more
        kwargs = env_kwargs_from_args(parser.parse_args(
            base + ["--warm-start", "--no-refine", "--admissible-evidence"]))
        assert kwargs["perception"] == {"ransac": {"warm_start": True,
                                                   "admissible_evidence": True},
                                        "refine": {"enabled": False}}
        config = scenario_config("table", **kwargs)
        assert config.perception.ransac.warm_start and not config.perception.refine.enabled
        assert config.perception.ransac.admissible_evidence
        assert "perception" not in env_kwargs_from_args(parser.parse_args(base))
        off = env_kwargs_from_args(parser.parse_args(base + ["--no-admissible-evidence"]))
        assert off["perception"] == {"ransac": {"admissible_evidence": False}}
        assert not scenario_config("table", **off).perception.ransac.admissible_evidence


def test_collect_and_probe_check_their_numbers_as_evaluate_does(capsys) -> None:
    """The three commands share their env flags (``add_env_arguments``): each has every flag
    ``evaluate.py`` gives the env, and a seed, episode count or set size out of range is the
    same one-line usage error in each (collect once took ``--seed -1``)."""
    from shapegrasp_env.evaluation.collect_cli import build_collect_parser, build_probe_parser

    def flags(parser) -> set[str]:
        return {s for a in parser._actions for s in a.option_strings}

    env_flags = {"--objects", "--objects-dir", "--procedural", "--procedural-seed",
                 "--procedural-classes", "--fast", "--hold-s", "--placement", "--no-refine",
                 "--warm-start", "--admissible-evidence"}
    common = ["--scenario", "table", "--out", "x"]
    for parser, more in ((build_parser(), ["--policy", "descriptor"]),
                         (build_collect_parser(), []), (build_probe_parser(), [])):
        assert env_flags <= flags(parser)
        for bad, says in ((["--episodes", "0", "--seed", "0"], "--episodes: must be >= 1"),
                          (["--episodes", "1", "--seed", "-1"], "--seed: must be in"),
                          (["--episodes", "1", "--seed", "0", "--procedural", "0"],
                           "--procedural: must be >= 1"),
                          (["--episodes", "1", "--seed", "0", "--hold-s", "nan"],
                           "--hold-s: must be finite")):
            with pytest.raises(SystemExit) as exit_info:
                parser.parse_args(common + more + bad)
            assert exit_info.value.code == 2
            assert says in capsys.readouterr().err
