"""``scripts/benchmark.py sensor / perception / bigmesh / replay``: the contract's keys
(design.md) and the floors measured in the same run (the trial's: tests/test_trial_benchmark.py)."""

from __future__ import annotations

import json

from shapegrasp_env.cli import bench_main


def _run(capsys, *argv: str) -> dict:
    assert bench_main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_sensor_benchmark_reports_its_ray_floor_and_a_mesh_row(capsys) -> None:
    result = _run(capsys, "sensor", "--frames", "1")
    assert {"ms_per_frame", "width", "height"} <= set(result)
    assert (result["width"], result["height"]) == (320, 240)
    for row in (result, result["mesh"]):
        assert row["viewpoints"] == 5 and row["frames"] == 5
        # The floor is the frame's own mj_multiRay calls cast again: part of the frame's work.
        assert 0.0 < row["floor_ms_per_frame"] < row["cpu_ms_per_frame"]
        assert row["floor_ratio"] > 1.0
        assert 1000 < row["rays_per_frame"] < 320 * 240
    assert result["object"] == "soda_can" and result["mesh"]["object"] == "pear"


def test_perception_benchmark_reports_stages_and_a_floor(capsys) -> None:
    result = _run(capsys, "perception", "--frames", "2", "--warmup", "1")
    assert {"hz", "ms_per_frame", "stages", "width", "height"} <= set(result)
    assert {"normals", "segmentation", "fitting"} <= set(result["stages"])
    assert 0.0 < result["floor_ms_per_frame"] < result["cpu_ms_per_frame"]
    assert result["floor_ratio"] == result["cpu_ms_per_frame"] / result["floor_ms_per_frame"]
    assert result["env_frame_cpu_hz"] == 1000.0 / result["env_frame_cpu_ms"] > 0.0


def test_perception_benchmark_times_the_envs_own_call(capsys, monkeypatch) -> None:
    """``env_frame_*`` times ``detect`` as the env calls it for every frame (no centroid
    stage), once beside each whole-pipeline call."""
    from shapegrasp_env.perception import PerceptionPipeline

    calls = []
    detect = PerceptionPipeline.detect

    def spy(self, *args, **kwargs):
        calls.append(kwargs.get("centroid", True))
        return detect(self, *args, **kwargs)

    monkeypatch.setattr(PerceptionPipeline, "detect", spy)
    _run(capsys, "perception", "--frames", "3", "--warmup", "1")
    assert calls == [True] + [False, True] * 3  # the warm-up, then env call + whole call


def test_bigmesh_benchmark_reports_setup_time_and_memory(capsys) -> None:
    result = _run(capsys, "bigmesh", "--triangles", "5000", "--frames", "1")
    assert abs(result["triangles"] - 5000) <= 10
    assert 0.0 < result["sensor_setup_s"] < 10.0
    assert 0.0 <= result["sensor_retained_rss_mb"] < 200.0
    assert result["sensor_extra_rss_mb"] < 200.0
    assert result["mesh_pixels"] > 100  # the mesh is in view and seen


def test_replay_benchmark_reports_single_and_vectorized_rates(tmp_path, capsys) -> None:
    from synthetic_collection import write_collection

    folder = write_collection(tmp_path / "c", n_episodes=12)
    assert bench_main(["replay", "--data", str(folder), "--steps", "640", "--json"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["steps_per_s"] > 0 and result["vec_steps_per_s"] > 0
    assert result["n_envs"] == 32 and result["episodes_in_data"] == 12
