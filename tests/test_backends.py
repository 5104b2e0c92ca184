"""backends.map_unordered, process backend: results, job errors, killed workers retried,
workers that die with their parent, init errors as one exception (Ray: test_ray_backend.py)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import fault_helpers as fh
import pytest

from shapegrasp_env.evaluation.backends import JobFailure, WorkerLost, map_unordered

ITEMS = list(range(8))


def outcomes(pairs) -> dict[int, object]:
    """item -> value (without the worker pid) or the failure text; each item exactly once."""
    pairs = list(pairs)
    got = [item for item, _ in pairs]
    assert sorted(got) == sorted(set(got)), f"an item came back twice: {got}"
    return {item: r.error if isinstance(r, JobFailure) else r[0] for item, r in pairs}


EXPECTED = {x: x * x + 10 for x in ITEMS if x != 4} | {4: "KeyError: 'four'"}


def test_inline_runs_in_this_process_and_reports_job_errors() -> None:
    pairs = list(map_unordered(fh.init, (10,), fh.square, ITEMS, workers=1))
    assert outcomes(pairs) == EXPECTED
    assert {r[1] for _, r in pairs if not isinstance(r, JobFailure)} == {os.getpid()}


def test_processes_give_the_inline_results(tmp_path: Path) -> None:
    pairs = list(map_unordered(fh.init, (10,), fh.square, ITEMS, workers=2))
    assert outcomes(pairs) == EXPECTED
    pids = {r[1] for _, r in pairs if not isinstance(r, JobFailure)}
    assert pids and os.getpid() not in pids  # in worker processes


def test_a_killed_worker_is_replaced_and_its_item_retried(tmp_path: Path) -> None:
    pairs = list(map_unordered(fh.init, (10, str(tmp_path)), fh.square, ITEMS, workers=2))
    assert (tmp_path / "killed_once").exists()  # a worker did die on item 3
    assert outcomes(pairs) == EXPECTED


def test_a_worker_killed_between_items_is_replaced(tmp_path: Path) -> None:
    """Killed while idle, by someone else: nothing is lost, nothing comes twice."""
    pairs = map_unordered(fh.init, (10,), fh.slow_square, ITEMS, workers=2,
                          in_flight_per_worker=1)
    first, (value, pid) = next(pairs)
    os.kill(pid, signal.SIGKILL)
    assert fh.wait_until(lambda: not fh.alive(pid), 5)
    got = outcomes([(first, (value, pid)), *pairs])
    assert got == EXPECTED


def test_an_item_that_kills_every_worker_becomes_a_failure(tmp_path: Path) -> None:
    (tmp_path / "always").touch()
    (tmp_path / "killed_once").touch()
    got = outcomes(map_unordered(fh.init, (10, str(tmp_path)), fh.square, ITEMS, workers=2,
                                 retries=1))
    assert got.pop(5).startswith("WorkerLost: the worker process died (killed by SIGKILL)")
    assert got == {k: v for k, v in EXPECTED.items() if k != 5}


def test_an_init_error_is_the_original_exception_without_worker_tracebacks(capfd) -> None:
    with pytest.raises(ValueError, match="bad.obj"):
        list(map_unordered(fh.failing_init, (), fh.square, ITEMS, workers=2))
    assert "Traceback" not in capfd.readouterr().err


def test_bad_arguments_are_refused() -> None:
    for kwargs in ({"workers": 0}, {"backend": "dask"}, {"retries": -1},
                   {"in_flight_per_worker": 0}):
        with pytest.raises(ValueError):
            map_unordered(fh.init, (0,), fh.square, ITEMS, **kwargs)
    assert list(map_unordered(fh.init, (0,), fh.square, [], workers=2)) == []
    with pytest.raises(WorkerLost):  # a worker that dies in init, again and again
        list(map_unordered(os._exit, (3,), fh.square, ITEMS, workers=2))


def test_closing_the_map_early_stops_its_workers(tmp_path: Path) -> None:
    pairs = map_unordered(fh.init, (10,), fh.square, ITEMS, workers=2, in_flight_per_worker=1)
    next(pairs)
    workers = fh.spawned_workers(os.getpid())
    assert len(workers) == 2
    pairs.close()
    assert fh.wait_until(lambda: not any(fh.alive(p) for p in workers), 5)


def test_workers_die_with_a_parent_killed_by_sigkill(tmp_path: Path) -> None:
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        import fault_helpers as fh
        from shapegrasp_env.evaluation.backends import map_unordered
        list(map_unordered(fh.init, (0, {str(tmp_path)!r}), fh.report_pid_and_sleep,
                           range(4), workers=2))
    """)
    parent = subprocess.Popen([sys.executable, "-c", script])
    try:
        assert fh.wait_until(lambda: len(list(tmp_path.glob("worker_*"))) == 2, 60)
        tree = fh.descendants(parent.pid)
        workers = {int(p.name.split("_")[1]) for p in tmp_path.glob("worker_*")}
        assert workers <= tree
    finally:
        parent.send_signal(signal.SIGKILL)
        parent.wait()
    assert fh.wait_until(lambda: not any(fh.alive(p) for p in tree), 5), \
        f"orphans left: {[p for p in tree if fh.alive(p)]}"


def test_the_ray_backend_without_ray_says_how_to_install_it(monkeypatch, tmp_path: Path,
                                                            capsys) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ImportError, match=r"pip install 'shapegrasp\[ray\]'"):
        map_unordered(fh.init, (0,), fh.square, ITEMS, workers=2, backend="ray")
    from shapegrasp_env.evaluation.evaluate import main

    argv = ["--scenario", "table", "--policy", "descriptor", "--episodes", "1", "--seed", "0",
            "--backend", "ray", "--out", str(tmp_path / "run")]
    assert main(argv) == 2
    assert "pip install 'shapegrasp[ray]'" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()  # refused before anything was written
