"""The examples in examples/ run (tiny budgets)."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

EXAMPLES = Path(__file__).parents[1] / "examples"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_cleanrl_ppo_trains_on_the_gymnasium_vector_env():
    ex = _load("cleanrl_ppo")
    lines = []
    args = ex.parse_args(["--num-envs", "8", "--num-steps", "32", "--total-steps", "512",
                          "--max-steps", "20", "--update-epochs", "2", "--num-minibatches",
                          "4", "--threads", "1"])  # fmt: skip
    stats = ex.train(args, log=lines.append)
    assert stats["steps"] == 512 and stats["updates"] == 2
    # every env ends by the 20-step time limit: 64 steps each, 3 episodes each
    assert stats["episodes"] == 8 * 3
    assert math.isfinite(stats["mean_return"]) and stats["mean_return"] < 0
    assert math.isfinite(stats["value_loss"]) and math.isfinite(stats["policy_loss"])
    assert stats["success_rate"] == 0.0  # 20 steps (2 s) reach no goal
    assert len(lines) == 2 and "env-steps/s" in lines[-1]
