"""Evaluation faults: a killed worker, a SIGKILLed evaluate.py, two runs on one folder.

Tiny episodes (fast observation, 1 s hold, three named objects) so the whole file stays short;
every run is compared record by record with one uninterrupted inline run of the same seeds.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import fault_helpers as fh
import pytest

from shapegrasp_env.evaluation.evaluate import main
from shapegrasp_env.evaluation.runner import RunSpec, read_records, run_episodes, seeded_specs

REPO = Path(__file__).resolve().parents[1]
EPISODES, SEED = 8, 3
OBJECTS = ("tennis_ball", "soda_can", "tea_box")
BASE = ["--scenario", "table", "--policy", "descriptor", "--objects", ",".join(OBJECTS),
        "--episodes", str(EPISODES), "--seed", str(SEED), "--fast", "--hold-s", "1",
        "--no-progress"]
RUN = RunSpec("table", "descriptor", {"fast": True, "objects": OBJECTS, "hold_s": 1.0})


def strip(records: list[dict]) -> list[dict]:
    """Records by index without wall time (the only field that may differ between runs)."""
    return [{k: v for k, v in r.items() if k != "wall_s"}
            for r in sorted(records, key=lambda r: r["index"])]


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> list[dict]:
    out = tmp_path_factory.mktemp("reference")
    assert main([*BASE, "--out", str(out)]) == 0
    records = read_records(out / "episodes.jsonl")
    assert [r["index"] for r in strip(records)] == list(range(EPISODES))
    assert not [r for r in records if "error" in r]
    return strip(records)


def kill_a_worker_once() -> tuple[list[int], object]:
    killed: list[int] = []

    def on_record(_: dict) -> None:
        if not killed:
            victim = min(fh.spawned_workers(os.getpid()))
            os.kill(victim, signal.SIGKILL)
            killed.append(victim)

    return killed, on_record


def test_a_killed_worker_is_replaced_and_its_episodes_rerun(reference, tmp_path: Path) -> None:
    killed, on_record = kill_a_worker_once()
    records = run_episodes(RUN, seeded_specs(EPISODES, SEED), tmp_path, workers=2,
                           progress=False, on_record=on_record)
    assert killed and not fh.alive(killed[0])
    assert strip(records) == reference
    assert strip(read_records(tmp_path / "episodes.jsonl")) == reference


def test_episodes_a_worker_took_down_are_error_records(reference, tmp_path: Path,
                                                       monkeypatch) -> None:
    """Past its retries, an episode whose worker died is an error record; the run goes on."""
    from shapegrasp_env.evaluation import runner
    from shapegrasp_env.evaluation.backends import JobFailure

    by_index = {r["index"]: r for r in reference}
    lost = {2, 5}

    def map_with_a_lost_worker(init, init_args, job, items, **_):
        for spec in items:  # the reference's records, but for the episodes a worker took down
            yield spec, (JobFailure(spec, "WorkerLost: the worker process died (killed by "
                                          "SIGKILL) while running this item, 2 time(s)")
                         if spec.index in lost else dict(by_index[spec.index]))

    monkeypatch.setattr(runner, "map_unordered", map_with_a_lost_worker)
    records = strip(run_episodes(RUN, seeded_specs(EPISODES, SEED), tmp_path, workers=2,
                                 progress=False))
    assert strip(read_records(tmp_path / "episodes.jsonl")) == records
    assert [r["index"] for r in records] == list(range(EPISODES))
    assert [r for r in records if r["index"] not in lost] == [
        r for r in reference if r["index"] not in lost]
    for r in (r for r in records if r["index"] in lost):
        assert r == {"index": r["index"], "seed": SEED + r["index"], "options": {},
                     "scenario": "table", "policy": "descriptor", "error": r["error"]}
        assert r["error"].startswith("WorkerLost: the worker process died")


def test_sigkill_of_evaluate_leaves_no_workers_and_a_resume_completes_it(
        reference, tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    first = subprocess.Popen([sys.executable, str(REPO / "scripts" / "evaluate.py"), *BASE,
                              "--workers", "2", "--out", str(out)], cwd=REPO,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        assert fh.wait_until(lambda: len(read_records(out / "episodes.jsonl")) >= 1, 120), \
            first.stderr.read().decode() if first.poll() is not None else "no record in 120 s"
        # a second run into the live run's folder, fresh or resumed, is refused naming its PID
        for extra in ([], ["--resume"]):
            assert main([*BASE, *extra, "--out", str(out)]) == 2
            assert f"in use by a live run (PID {first.pid})" in capsys.readouterr().err
        workers = fh.descendants(first.pid)
        assert len(fh.spawned_workers(first.pid)) == 2
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait()
    done = read_records(out / "episodes.jsonl")
    assert len(done) < EPISODES, "the run ended before it was killed: nothing was tested"
    assert fh.wait_until(lambda: not any(fh.alive(p) for p in workers), 5), \
        f"orphaned worker processes: {[p for p in workers if fh.alive(p)]}"
    # the dead run's lock is taken over; the resume (inline) runs only what is missing
    assert main([*BASE, "--resume", "--out", str(out)]) == 0
    resumed = read_records(out / "episodes.jsonl")
    assert strip(resumed) == reference  # no record lost, none doubled, the same outcomes
    assert strip(resumed[:len(done)]) == strip(done)  # the kept records were not rewritten


def test_a_bad_mesh_with_two_workers_is_one_named_error_line(tmp_path: Path, capfd) -> None:
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    (meshes / "flat.obj").write_text("v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nf 1 2 3\n")
    argv = [*BASE[:4], "--objects-dir", str(meshes), *BASE[6:], "--workers", "2",
            "--out", str(tmp_path / "run")]
    assert main(argv) == 2
    lines = [x for x in capfd.readouterr().err.splitlines() if x.strip()]  # workers' too
    assert len(lines) == 1 and lines[0].startswith("error: ") and "flat.obj" in lines[0], lines
