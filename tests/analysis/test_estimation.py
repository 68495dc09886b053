"""Evaluation under sensor noise: the recorder keeps truth and estimate, the estimation-error
plot reads them from the saved file, and `--noise` works on evaluate and bench."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auv3d.analysis.evaluate import AutopilotPolicy, evaluate
from auv3d.analysis.plotting import estimation_errors, plot_estimation_errors
from auv3d.analysis.rollout import Rollout
from auv3d.cli import main


def test_rollouts_record_truth_and_estimate_and_the_errors_plot(tmp_path):
    metrics, rollouts = evaluate(AutopilotPolicy(), "test_path_current", 2, 1000, noise=1.0)
    ro = rollouts[0]
    T = ro.x.shape[0]
    assert ro.meas.shape == (T, 15) and ro.track_est.shape == (T, 10)
    assert ro.meta["noise"] == 1.0
    path = ro.save(tmp_path / "ro.npz")
    back = Rollout.load(path)
    np.testing.assert_array_equal(back.meas, ro.meas)
    err = estimation_errors(back)
    assert err["position_m"].shape == (T,)
    assert 0 < err["position_m"].mean() < 3.0  # realistic DR + 1 m fixes
    assert err["current_m_s"][0] > 0.5 > 0.1 > err["current_m_s"][-100:].mean()  # 0.75 m/s current
    png = plot_estimation_errors(back, tmp_path / "est.png")
    assert png.stat().st_size > 10_000
    # `auv3d plot` draws it beside the trajectory for a rollout that holds an estimate
    assert main(["plot", str(path), "--out", str(tmp_path / "figs")]) == 0
    assert (tmp_path / "figs" / "ro_nav.png").stat().st_size > 10_000
    # exact sensing records no estimate, and the plot says so
    _, exact = evaluate(AutopilotPolicy(), "test_path", 1, 1000)
    assert exact[0].meas.shape[0] == 0
    with pytest.raises(ValueError, match="no state estimate"):
        estimation_errors(exact[0])


def test_noise_zero_evaluation_is_the_exact_one():
    a, _ = evaluate(AutopilotPolicy(), "test_path_current", 2, 1000, record=False)
    b, _ = evaluate(AutopilotPolicy(), "test_path_current", 2, 1000, record=False, noise=0.0)
    assert a == b
    c, _ = evaluate(AutopilotPolicy(), "test_path_current", 2, 1000, record=False, noise=2.0)
    assert c["mean_tracking_error_m"] != a["mean_tracking_error_m"]


def test_cli_evaluate_and_bench_take_noise(tmp_path, capsys):
    out = tmp_path / "ev"
    assert main(["evaluate", "autopilot", "--scenario", "test_path", "--episodes", "2",
                 "--noise", "1", "--out", str(out)]) == 0  # fmt: skip
    assert json.loads((out / "metrics.json").read_text())["test_path"]["episodes"] == 2
    assert main(["evaluate", "autopilot", "--scenario", "test_path", "--episodes", "1",
                 "--noise", "-1"]) == 2  # fmt: skip
    assert "error: noise must be a number >= 0" in capsys.readouterr().err
    js = tmp_path / "bench.json"
    assert main(["bench", "--scenario", "beginner", "--num-envs", "4", "--seconds", "0.2",
                 "--noise", "1", "--json", str(js)]) == 0  # fmt: skip
    rec = json.loads(js.read_text())[0]
    assert rec["noise"] == 1 and rec["ratio"] == pytest.approx(
        rec["noisy_steps_per_s"] / rec["exact_steps_per_s"]
    )
