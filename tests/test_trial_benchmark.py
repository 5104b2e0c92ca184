"""``scripts/benchmark.py trial`` prints its documented keys (``shapegrasp-bench --help``) as
its last JSON line."""

from __future__ import annotations

import json

from shapegrasp_env.cli import bench_main


def test_trial_benchmark_reports_the_contract_keys(capsys):
    assert bench_main(["trial", "--json", "--repeats", "1", "--hold-s", "0.5"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert {"wall_s", "sim_s", "realtime_factor"} <= set(result)
    assert result["successes"] == 1
    assert result["sim_s"] > 5.0  # transit, approach, close, lift, 0.5 s hold
    assert result["realtime_factor"] == result["sim_s"] / result["wall_s"]
    # The floor: the trial's recorded controls replayed from its initial state with bare
    # mj_step end in the trial's final state, and take less time than the trial.
    assert result["floor_replay_max_diff"] == 0.0
    assert 0.0 < result["floor_cpu_s"] < result["cpu_s"]
    assert result["floor_cpu_ratio"] > 1.0
    assert result["floor_realtime_factor"] == result["sim_s"] / result["floor_wall_s"]
    assert result["floor_ratio"] == result["wall_s"] / result["floor_wall_s"]  # one repeat
