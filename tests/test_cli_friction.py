"""The scripts a newcomer meets first: help on every option, one-line errors for unknown
choices, and reproduce_paper.py's closing results tables."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest
from script_module import load_script

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "evaluation_results" / "reproduce"


class _Parsed(Exception):
    def __init__(self, parser: argparse.ArgumentParser) -> None:
        self.parser = parser


def _parser_of(main, monkeypatch) -> argparse.ArgumentParser:
    """The parser a ``main(argv)`` builds, caught when it starts parsing."""
    def catch(self, args=None, namespace=None):
        raise _Parsed(self)

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", catch)
    with pytest.raises(_Parsed) as caught:
        main([])
    return caught.value.parser


def _options_without_help(parser: argparse.ArgumentParser, prefix: str = "") -> list[str]:
    missing = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                missing += _options_without_help(sub, f"{prefix}{name} ")
        elif action.option_strings and not action.help:
            missing.append(prefix + action.option_strings[-1])
    return missing


def _mains():
    from shapegrasp_env.cli import bench_main
    from shapegrasp_env.evaluation.reproduce_cli import main as reproduce_main
    from shapegrasp_env.perception.perceive_cli import main as perceive_main

    return {
        "benchmark.py": bench_main,
        "reproduce_paper.py": reproduce_main,
        "perceive.py": perceive_main,
        "view_scene.py": load_script("view_scene.py").main,
        "figure_episode.py": load_script("figure_episode.py").main,
        "perception_equivalence.py": load_script("perception_equivalence.py").main,
        "trial_equivalence.py": load_script("trial_equivalence.py").main,
    }


@pytest.mark.parametrize("script", ["benchmark.py", "reproduce_paper.py", "perceive.py",
                                    "view_scene.py", "figure_episode.py",
                                    "perception_equivalence.py", "trial_equivalence.py"])
def test_every_option_has_help_text(script, monkeypatch):
    parser = _parser_of(_mains()[script], monkeypatch)
    assert _options_without_help(parser) == []


def test_figure_episode_unknown_object_is_one_line_listing_the_objects(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "figure_episode.py"),
                           "--object", "unicorn"], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
    assert "unknown object 'unicorn'" in proc.stderr and "soda_can" in proc.stderr
    assert not (tmp_path / "runs").exists()


def test_figure_episode_writes_under_runs_by_default_not_docs(monkeypatch):
    parser = _parser_of(load_script("figure_episode.py").main, monkeypatch)
    out = next(a for a in parser._actions if "--out" in a.option_strings)
    assert out.default is None and "runs/figures/" in out.help


def _committed_summaries() -> dict:
    folders = {"A": "A_tripod", "B": "B_table", "B_no_refine": "B_table_no_refine",
               "C": "C_clutter"}
    return {k: json.loads((RESULTS / f / "summary.json").read_text()) for k, f in folders.items()}


def test_reproduce_paper_prints_the_results_tables(tmp_path, capsys, monkeypatch):
    """main() ends with the experiments' tables, made from the summaries the run returns."""
    from shapegrasp_env.evaluation import reproduce as reproduce_mod
    from shapegrasp_env.evaluation.reproduce_cli import main

    done = _committed_summaries()
    monkeypatch.setattr(reproduce_mod, "reproduce", lambda opts: done)
    assert main(["--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    b_sphere = next(t for t in done["B"]["strategies"] if t["strategy"] == "sphere")
    b_sphere_off = next(t for t in done["B_no_refine"]["strategies"]
                        if t["strategy"] == "sphere")
    low, high = b_sphere["ci95_given_predicted"]
    row = (f"| sphere | {b_sphere['predicted']} | {b_sphere['successes']} | "
           f"{100 * b_sphere['success_given_predicted']:.1f} % [{100 * low:.1f}, "
           f"{100 * high:.1f}] | {b_sphere_off['successes']} |")
    assert row in out, out
    for t in done["A"]["strategies"]:
        assert (f"| {t['strategy']} | {t['trials']} | {t['predicted']} | {t['successes']} |"
                in out)
    c = done["C"]
    assert f"{c['objects_cleared']} of {c['objects_total']} objects cleared" in out
    assert out.rstrip().endswith(f"under {tmp_path}")


def test_help_and_code_point_to_docs_the_repo_ships(capsys):
    """No ``design.md`` (a project file outside the repo) in ``shapegrasp-bench --help`` or in
    the package's, policies' and scripts' sources."""
    from shapegrasp_env.cli import bench_main

    with pytest.raises(SystemExit):
        bench_main(["--help"])
    assert "design.md" not in capsys.readouterr().out
    offending = [str(p.relative_to(ROOT)) for folder in ("shapegrasp_env", "policies", "scripts")
                 for p in (ROOT / folder).rglob("*.py") if "design.md" in p.read_text()]
    assert offending == []
