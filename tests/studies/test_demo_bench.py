"""End-to-end runs of `auv3d demo` and `auv3d bench` on tiny budgets."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auv3d.cli import main


def test_demo_writes_summary_and_figures(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "test_path" in out and "test_path_current" in out
    demo = json.loads((tmp_path / "demo.json").read_text())
    for name, limit in (("test_path", 1.0), ("test_path_current", 1.5)):
        s = demo[name]
        assert s["success"] is True
        assert 0 < s["mean_tracking_error_m"] <= limit
        assert s["max_tracking_error_m"] >= s["mean_tracking_error_m"]
        assert 50 < s["time_s"] < 400
    for png in (
        "trajectory_3d.png",
        "test_path_timeseries.png",
        "test_path_current_timeseries.png",
    ):
        assert (tmp_path / png).stat().st_size > 20_000


def test_env_bench_json_records(tmp_path):
    path = tmp_path / "bench.json"
    assert main(["bench", "--scenario", "beginner", "deadend", "--num-envs", "4", "--seconds",
                 "0.2", "--json", str(path)]) == 0  # fmt: skip
    records = json.loads(path.read_text())
    assert [(r["scenario"], r["mode"], r["num_envs"]) for r in records] == [
        ("beginner", "single", 1), ("beginner", "batched", 4),
        ("deadend", "single", 1), ("deadend", "batched", 4),
    ]  # fmt: skip
    for r in records:
        assert r["steps_per_s"] > 100 and r["threads"] >= 1


def test_env_bench_survives_episodes_that_end_within_its_warm_up():
    # random actions fly into the seabed within the single env's 200 warm-up steps: the
    # bench resets there too (it raised ResetNeeded before)
    from auv3d.studies.bench import _single

    assert _single("terrain", 0.2) > 100


def test_env_bench_measures_the_v1_task_with_noise(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert main(["bench", "--version", "v1", "--noise", "1", "--scenario", "beginner",
                 "--num-envs", "4", "--seconds", "0.2", "--json", str(path)]) == 0  # fmt: skip
    assert "task v1" in capsys.readouterr().out
    (rec,) = json.loads(path.read_text())
    assert rec["version"] == "v1" and rec["noise"] == 1.0
    assert rec["exact_steps_per_s"] > 100 and rec["noisy_steps_per_s"] > 100
    assert rec["ratio"] == pytest.approx(rec["noisy_steps_per_s"] / rec["exact_steps_per_s"])
    pairs = np.array(rec["pairs"])  # the medians of alternating (exact, noisy) measurements
    assert pairs.shape == (3, 2)
    np.testing.assert_allclose(np.median(pairs, axis=0), [rec["exact_steps_per_s"],
                                                          rec["noisy_steps_per_s"]])  # fmt: skip


def test_train_bench_json_record(tmp_path):
    path = tmp_path / "train.json"
    assert main(["bench", "--train", "--preset", "default", "--train-steps", "2048", "--json",
                 str(path)]) == 0  # fmt: skip
    (rec,) = json.loads(path.read_text())
    assert rec["preset"] == "default" and rec["num_envs"] == 64
    assert rec["env_steps_per_s"] > 100 and rec["steps"] >= 2048


def test_bench_bad_arguments(capsys):
    assert main(["bench", "--seconds", "0"]) == 2
    assert "--seconds" in capsys.readouterr().err
    assert main(["bench", "--version", "v9", "--seconds", "0.1"]) == 2
    assert "unknown task version 'v9'" in capsys.readouterr().err


def test_bench_reports_the_load_and_warns_when_busy(tmp_path, capsys, monkeypatch):
    import numba

    from auv3d.common import threads
    from auv3d.studies import bench

    before = numba.get_num_threads()
    path = tmp_path / "bench.json"
    monkeypatch.setattr(threads, "available_cpus", lambda: 2)
    monkeypatch.setattr(bench, "available_cpus", lambda: 2)
    for load, busy in ((0.1, False), (1.7, True)):
        monkeypatch.setattr(threads, "load_average", lambda load=load: load)
        monkeypatch.setattr(bench, "load_average", lambda load=load: load)
        try:
            assert main(["bench", "--scenario", "beginner", "--num-envs", "4", "--seconds",
                         "0.1", "--threads", "1", "--json", str(path)]) == 0  # fmt: skip
        finally:
            numba.set_num_threads(before)
        out = capsys.readouterr().out
        assert f"load average {load:.2f}" in out
        assert ("warning: the machine is busy (load average 1.70 on 2 CPUs)" in out) == busy
        records = json.loads(path.read_text())
        assert all(r["load_average"] == load and r["threads"] == 1 for r in records)
