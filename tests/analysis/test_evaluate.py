"""evaluate.py: statistics, batched vs episode-by-episode evaluation, the autopilot policy."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from auv3d.analysis.evaluate import (
    AutopilotPolicy,
    evaluate,
    summarise,
    wilson_interval,
    write_tables,
)
from auv3d.analysis.rollout import Rollout
from auv3d.cli import main


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    [  # reference values: Wilson score interval, z = 1.96
        (0, 100, 0.0, 0.036994),
        (100, 100, 0.963006, 1.0),
        (50, 100, 0.403832, 0.596168),
        (1, 10, 0.017876, 0.404150),
    ],
)
def test_wilson_interval_known_values(k, n, lo, hi):
    a, b = wilson_interval(k, n)
    assert a == pytest.approx(lo, abs=1e-5)
    assert b == pytest.approx(hi, abs=1e-5)


def test_wilson_interval_bad_input():
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(5, 3)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def _summary(success, collision, err, clearance=math.inf, reason="success", final=0.5):
    return {"success": success, "collision": collision, "mean_tracking_error_m": err,
            "iae_cross_track_m_s": 2 * err, "iae_vertical_track_m_s": 3 * err,
            "min_clearance_m": clearance, "control_effort": 1.0, "time_s": 10.0,
            "progress_fraction": 1.0, "end_reason": reason,
            "final_distance_m": final}  # fmt: skip


def test_summarise_hand_made_episodes():
    s = [
        _summary(True, False, 1.0),
        _summary(False, True, 3.0, 0.5, "collision"),
        _summary(True, False, 2.0, 4.0),
        _summary(False, False, 6.0, reason="time_limit", final=40.0),
    ]
    m = summarise(s, "x")
    assert m["median_final_distance_m"] == 0.5
    assert m["episodes"] == 4
    assert m["success_rate"] == 0.5 and m["collision_rate"] == 0.25
    assert m["success_ci95"] == list(wilson_interval(2, 4))
    assert m["mean_tracking_error_m"] == pytest.approx(3.0)
    assert m["iae_vertical_track_m_s"] == pytest.approx(9.0)
    assert m["min_clearance_m"] == 0.5 and m["mean_min_clearance_m"] == pytest.approx(2.25)
    assert m["end_reasons"] == {"success": 2, "collision": 1, "time_limit": 1}


def test_batched_evaluation_equals_episode_by_episode():
    batched, ros = evaluate(AutopilotPolicy(), "advanced", episodes=3, seed=7)
    singles = [
        evaluate(AutopilotPolicy(), "advanced", episodes=1, seed=7 + i)[1][0] for i in range(3)
    ]
    for a, b in zip(ros, singles, strict=True):
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.reward, b.reward)
        assert a.meta["end_reason"] == b.meta["end_reason"]
    assert batched["episodes"] == 3


def test_autopilot_policy_follows_the_test_path():
    m, ros = evaluate(AutopilotPolicy(), "test_path", episodes=1)
    assert m["success_rate"] == 1.0 and m["mean_tracking_error_m"] < 0.2
    ro = ros[0]
    # The recorded rewards are the sums of the recorded terms
    np.testing.assert_allclose(ro.reward, ro.reward_terms.sum(axis=1), atol=1e-4)
    assert ro.sonar.shape[1:] == (15, 15) and ro.sonar_t[0] == 0.0


def test_metrics_files_and_rollout_round_trip(tmp_path):
    m, ros = evaluate(AutopilotPolicy(), "intermediate", episodes=2, seed=3)
    write_tables({"intermediate": m}, tmp_path)
    loaded = json.loads((tmp_path / "metrics.json").read_text())["intermediate"]
    for key in ("episodes", "success_rate", "collision_rate", "mean_tracking_error_m",
                "success_ci95", "collision_ci95"):  # fmt: skip
        assert key in loaded
    assert (tmp_path / "metrics.md").read_text().count("\n") == 3
    path = ros[0].save(tmp_path / "r.npz")
    back = Rollout.load(path)
    np.testing.assert_array_equal(back.sonar, ros[0].sonar)
    assert back.meta["end_reason"] == ros[0].meta["end_reason"]


def test_cli_evaluate_and_plot(tmp_path, capsys):
    out = tmp_path / "ev"
    assert main(["evaluate", "autopilot", "--scenario", "test_path", "--episodes", "2",
                 "--out", str(out), "--save-rollouts", "1"]) == 0  # fmt: skip
    assert "test_path" in capsys.readouterr().out
    m = json.loads((out / "metrics.json").read_text())["test_path"]
    assert m["episodes"] == 2 and m["success_rate"] == 1.0
    rollouts = sorted((out / "rollouts").glob("*.npz"))
    assert len(rollouts) == 1
    figs = tmp_path / "figs"
    assert main(["plot", str(rollouts[0]), "--out", str(figs)]) == 0
    for png in figs.glob("*.png"):
        assert png.stat().st_size > 10_000
    # the trajectory (3D and views), the time series and the sonar view from the saved scans
    stem = rollouts[0].stem
    assert sorted(p.name for p in figs.glob("*.png")) == sorted(
        ["trajectory_3d.png", f"{stem}_timeseries.png", f"{stem}_sonar.png"]
    )


def test_cli_clear_errors(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    assert main(["plot", str(bad)]) == 2
    assert "not a rollout file" in capsys.readouterr().err
    assert main(["evaluate", str(tmp_path / "missing")]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["evaluate", "autopilot", "--episodes", "0"]) == 2
    assert "episodes" in capsys.readouterr().err


def test_cli_render_writes_an_animation(tmp_path):
    from PIL import Image

    out = tmp_path / "ep.gif"
    assert main(["render", "autopilot", "--scenario", "horizontal", "--out", str(out),
                 "--every", "40"]) == 0  # fmt: skip
    with Image.open(out) as im:
        assert im.n_frames >= 5 and im.size == (1080, 720)  # 3D view and sonar panel
        frame = np.asarray(im.convert("RGB"))
        assert frame.std() > 5  # not a blank image
    assert Rollout.load(out.with_suffix(".npz")).meta["end_reason"] == "collision"
    assert main(["render", "autopilot", "--out", str(tmp_path / "x.mp4")]) == 2


def test_evaluate_progress_bar_counts_finished_episodes(capsys):
    from auv3d.analysis.evaluate import AutopilotPolicy
    from auv3d.envs.config import EnvConfig as Cfg
    from auv3d.envs.config import default_env_config, env_dict, from_dict

    cfg = from_dict(Cfg, env_dict({"episode": {"max_steps": 30}}))
    assert default_env_config("v0").episode.max_steps == 4000
    evaluate(AutopilotPolicy(2), "beginner", 2, 0, config=cfg, record=False, progress=True)
    err = capsys.readouterr().err
    assert "evaluate beginner" in err and "2/2 episodes done" in err
    evaluate(AutopilotPolicy(2), "beginner", 2, 0, config=cfg, record=False)
    assert capsys.readouterr().err == ""


# --------------------------------------------------------------------------------------------
# Only the saved episodes are recorded; bad counts and repeated scenarios are refused
# --------------------------------------------------------------------------------------------


def test_recording_the_first_k_episodes_equals_recording_all():
    m_all, all_ros = evaluate(AutopilotPolicy(), "advanced", episodes=5, seed=11)
    m_two, two = evaluate(AutopilotPolicy(), "advanced", episodes=5, seed=11, record=2)
    m_none, none = evaluate(AutopilotPolicy(), "advanced", episodes=5, seed=11, record=False)
    assert len(all_ros) == 5 and len(two) == 2 and none == []
    assert m_all == m_two == m_none  # the metrics come from summaries, not from recordings
    for a, b in zip(all_ros[:2], two, strict=True):
        for k in ("x", "t", "fins", "action", "reward", "reward_terms", "sonar", "sonar_t"):
            np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
        assert a.meta == b.meta


def test_recording_memory_is_bounded_by_the_recorded_episodes():
    import tracemalloc

    def peak(record):
        tracemalloc.start()
        evaluate(AutopilotPolicy(), "beginner", episodes=40, seed=0, record=record)
        p = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return p

    evaluate(AutopilotPolicy(), "beginner", episodes=2, seed=0)  # compile outside the count
    full, two, none = peak(True), peak(2), peak(False)
    assert full > 10 * (two - none)  # 40 recorded episodes cost > 10x what 2 cost
    assert two < 0.2 * full


@pytest.mark.parametrize("bad", [-1, 1.5, "3"])
def test_evaluate_refuses_bad_record_counts(bad):
    with pytest.raises(ValueError, match="record must be"):
        evaluate(AutopilotPolicy(), "beginner", episodes=2, record=bad)


def test_rollouts_name_their_controller():
    _, ros = evaluate(AutopilotPolicy(), "beginner", episodes=1)
    meta = ros[0].meta
    assert meta["controller"] == "autopilot" and meta["lambda_r"] is None
    assert meta["version"] == "v0" and meta["auv3d_version"]


def test_cli_evaluate_refuses_negative_save_rollouts_and_repeated_scenarios(tmp_path, capsys):
    out = tmp_path / "ev"
    assert main(["evaluate", "autopilot", "--scenario", "beginner", "--episodes", "2",
                 "--out", str(out), "--save-rollouts", "-1"]) == 2  # fmt: skip
    assert "--save-rollouts must be >= 0, got -1" in capsys.readouterr().err
    assert not out.exists()
    assert main(["evaluate", "autopilot", "--scenario", "beginner", "intermediate", "beginner",
                 "--episodes", "1"]) == 2  # fmt: skip
    assert "--scenario beginner given more than once" in capsys.readouterr().err
    assert main(["evaluate", "autopilot", "--scenario", "beginner", "--episodes", "3",
                 "--out", str(out), "--save-rollouts", "0"]) == 0  # fmt: skip
    assert json.loads((out / "metrics.json").read_text())["beginner"]["episodes"] == 3
    assert not list(out.glob("rollouts/*.npz"))


def test_controller_meta_of_a_policy_with_fixed_or_drawn_lambda():
    from pathlib import Path

    from auv3d.analysis.evaluate import controller_meta
    from auv3d.envs.config import default_env_config

    class Folder:
        path = Path("agents/v1/x")

    fixed = default_env_config("v0").replace(reward={"lambda_r": 0.3})
    m = controller_meta(Folder(), fixed)
    assert m["controller"] == "agents/v1/x" and m["lambda_r"] == 0.3 and m["version"] == "v0"
    assert "lambda_r_range" not in m
    drawn = default_env_config("v1").replace(reward={"lambda_r_range": [0.1, 0.9]})
    m = controller_meta(Folder(), drawn)
    assert m["lambda_r"] is None and m["lambda_r_range"] == [0.1, 0.9] and m["version"] == "v1"


def test_batches_of_episodes_give_the_numbers_of_one_batch(monkeypatch):
    """Issue 21, case 3: episodes are flown in batches of EVAL_BATCH so that memory does not
    grow with the count; the metrics and recordings are those of one batch."""
    import auv3d.analysis.evaluate as ev

    one, ros_one = evaluate(AutopilotPolicy(), "advanced", episodes=5, seed=3, record=3)
    monkeypatch.setattr(ev, "EVAL_BATCH", 2)
    from auv3d.envs import core

    made, real = [], core.AUVBatch

    def counting(n, *a, **k):  # evaluate builds its batches through core.AUVBatch
        made.append(n)
        return real(n, *a, **k)

    monkeypatch.setattr(core, "AUVBatch", counting)
    many, ros_many = evaluate(AutopilotPolicy(), "advanced", episodes=5, seed=3, record=3)
    assert made == [2, 2, 1]
    assert many == one
    assert [r.meta["episode"] for r in ros_many] == [0, 1, 2]
    for a, b in zip(ros_one, ros_many, strict=True):
        assert a.meta == b.meta
        np.testing.assert_array_equal(a.x, b.x)


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"episodes": 10**9}, r"episodes must be at most 100,000 per scenario"),
        ({"episodes": True}, "episodes must be a positive integer"),
        ({"episodes": 2000, "record": True}, "record at most 1,024 episodes"),
    ],
)
def test_evaluate_refuses_what_cannot_fit(kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        evaluate(AutopilotPolicy(), "beginner", **kwargs)


def test_a_corrupt_rollout_leaves_no_file_open(tmp_path):
    import gc
    import warnings

    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"PK\x03\x04" + bytes(100))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(ValueError, match="not a readable rollout file"):
            Rollout.load(junk)
        gc.collect()
    assert not [w for w in caught if issubclass(w.category, ResourceWarning)]


def test_markdown_table_prints_rates_in_percent_and_names_both_clearances():
    from auv3d.analysis.evaluate import markdown_table

    m = {"scenario": "expert", "episodes": 100, "success_rate": 0.99, "success_ci95": [0.945, 1.0],
         "collision_rate": 0.01, "collision_ci95": [0.0, 0.055], "mean_tracking_error_m": 1.234,
         "iae_cross_track_m_s": 40.2, "iae_vertical_track_m_s": 12.0,
         "mean_min_clearance_m": 4.5, "min_clearance_m": 1.25, "control_effort": 3.0,
         "episode_time_s": 120.4, "end_reasons": {"success": 99, "collision": 1}}  # fmt: skip
    head, _, row = markdown_table({"expert": m}).splitlines()
    cells = dict(zip(head.strip("|").split(" | "), row.strip("|").split(" | "), strict=True))
    cells = {k.strip(): v.strip() for k, v in cells.items()}
    assert cells["success [%]"] == "99" and cells["success 95% CI [%]"] == "[94, 100]"
    assert cells["collision [%]"] == "1" and cells["collision 95% CI [%]"] == "[0, 6]"
    assert cells["min clearance, mean of the episodes' [m]"] == "4.50"
    assert cells["min clearance, least episode's [m]"] == "1.25"
