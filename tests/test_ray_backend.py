"""The Ray backend on a local ``ray.init(num_cpus=2)``: map_unordered's semantics (killed
actors retried, init errors), and evaluation records equal to the process backend's, also
across an interruption and a resume."""

from __future__ import annotations

from pathlib import Path

import fault_helpers as fh
import pytest

from shapegrasp_env.evaluation.backends import JobFailure, map_unordered
from shapegrasp_env.evaluation.runner import RunSpec, read_records, run_episodes, seeded_specs

ITEMS = list(range(8))
EXPECTED = {x: x * x + 10 for x in ITEMS if x != 4} | {4: "KeyError: 'four'"}


def outcomes(pairs) -> dict[int, object]:
    pairs = list(pairs)
    got = [item for item, _ in pairs]
    assert sorted(got) == sorted(set(got)), f"an item came back twice: {got}"
    return {item: r.error if isinstance(r, JobFailure) else r[0] for item, r in pairs}


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": str(Path(__file__).parent)}})
    yield ray
    ray.shutdown()


def test_ray_gives_the_process_results_and_retries_a_killed_worker(ray_local,
                                                                   tmp_path: Path) -> None:
    got = outcomes(map_unordered(fh.init, (10, str(tmp_path)), fh.square, ITEMS, workers=2,
                                 backend="ray"))
    assert (tmp_path / "killed_once").exists()
    assert got == EXPECTED
    (tmp_path / "always").touch()
    got = outcomes(map_unordered(fh.init, (10, str(tmp_path)), fh.square, ITEMS, workers=2,
                                 backend="ray", retries=0))
    assert got.pop(5).startswith("WorkerLost: the Ray worker died")
    with pytest.raises(ValueError, match="bad.obj"):
        list(map_unordered(fh.failing_init, (), fh.square, ITEMS, workers=1, backend="ray"))


class Interrupt(Exception):
    pass


def test_ray_gives_the_process_records_and_resumes_an_interrupted_run(ray_local,
                                                                      tmp_path: Path) -> None:
    run = RunSpec("table", "descriptor", {"fast": True, "objects": ("soda_can", "tea_box"),
                                          "hold_s": 1.0})
    specs = seeded_specs(4, 7)

    def by_index(records: list[dict]) -> list[dict]:  # every field but the wall time
        return [{k: v for k, v in r.items() if k != "wall_s"}
                for r in sorted(records, key=lambda r: r["index"])]

    reference = by_index(run_episodes(run, specs, tmp_path / "process", progress=False))

    def stop_after_two(_: dict) -> None:
        if len(read_records(tmp_path / "ray" / "episodes.jsonl")) == 2:
            raise Interrupt

    with pytest.raises(Interrupt):
        run_episodes(run, specs, tmp_path / "ray", workers=2, backend="ray", progress=False,
                     on_record=stop_after_two)
    kept = read_records(tmp_path / "ray" / "episodes.jsonl")
    assert len(kept) == 2
    resumed = run_episodes(run, specs, tmp_path / "ray", workers=2, backend="ray",
                           resume=True, progress=False)
    assert by_index(resumed) == reference
    assert by_index(read_records(tmp_path / "ray" / "episodes.jsonl")) == reference
