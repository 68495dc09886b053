"""reproduce.py: curve fits, agent discovery and the report end to end on a tiny budget."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auv3d.cli import main
from auv3d.reproduce import PAPER, discover_agents, fit_trends


def test_fits_recover_known_parameters():
    lams = np.array([0.1, 0.3, 0.5, 0.7, 0.9])
    success = 0.2 * lams**2 - 0.5 * lams + 0.9
    collision = 0.05 * np.exp(2.5 * lams) + 0.01
    error = 8.0 * np.exp(-1.5 * lams) + 0.5
    fits = fit_trends(lams, success, collision, error)
    np.testing.assert_allclose(fits["success"]["params"], [0.2, -0.5, 0.9], atol=1e-9)
    np.testing.assert_allclose(fits["collision"]["params"], [0.05, 2.5, 0.01], rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(fits["error"]["params"], [8.0, -1.5, 0.5], rtol=1e-4)


def _tiny_agents(folder, lams=(0.9, 0.5, 0.1)):
    from stable_baselines3 import PPO

    from auv3d.envs.vec_env import AUVVecEnv
    from auv3d.policy import export_policy

    env = AUVVecEnv(2, "beginner", seed=0)
    for k, lam in enumerate(lams):
        model = PPO("MlpPolicy", env, n_steps=8, batch_size=16, seed=k, device="cpu",
                    policy_kwargs={"net_arch": [8]})  # fmt: skip
        export_policy(model, folder / f"lambda{lam}", {"lambda_r": lam})


def test_discover_agents_sorted_and_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        discover_agents(tmp_path / "missing")
    with pytest.raises(ValueError, match="no policy folders"):
        discover_agents(tmp_path)
    _tiny_agents(tmp_path, (0.1, 0.9, 0.5))
    assert [a[1] for a in discover_agents(tmp_path)] == [0.9, 0.5, 0.1]


def test_reproduce_end_to_end(tmp_path):
    agents = tmp_path / "agents"
    _tiny_agents(agents)
    out = tmp_path / "report"
    assert main(["reproduce", "--agents", str(agents), "--out", str(out), "--episodes", "2",
                 "--no-progress"]) == 0  # fmt: skip
    report = (out / "report.md").read_text()
    # The paper's published numbers stand beside ours
    assert "| paper λ_r=0.5 | success | 100 | 100 | 86 | 59 | 86 |" in report
    assert "0.45 | 0.52 | 15 %" in report
    metrics = json.loads((out / "metrics.json").read_text())
    q = metrics["quantitative"]
    assert set(q) == {"λ_r=0.9", "λ_r=0.5", "λ_r=0.1", "autopilot"}
    for label in q:
        for level in ("intermediate", "proficient", "advanced", "expert"):
            assert q[label][level]["episodes"] == 2
    assert set(metrics["trends"]) == {"success", "collision", "error"}
    for name in ("test_path_3d", "deadend_3d", "horizontal_3d", "vertical_3d", "sonar_deadend",
                 "sector_weights", "lambda_fits", "test_path_compare"):  # fmt: skip
        png = out / "figures" / f"{name}.png"
        assert png.stat().st_size > 10_000, name
    assert len(list((out / "rollouts").glob("*.npz"))) == 4 * 5
    page = (out / "report.html").read_text()
    assert (
        page.count("<table>") == 3 and '<img alt="sonar" src="figures/sonar_deadend.png">' in page
    )
    assert "<td>paper λ_r=0.5</td><td>success</td><td>100</td>" in page


def test_paper_table_is_the_published_one():
    assert PAPER["quantitative"][0.9]["collision"] == (16, 28, 34, 38)
    assert PAPER["quantitative"][0.1]["error"] == (3.98, 6.15, 7.91, 7.33)
