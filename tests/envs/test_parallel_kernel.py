"""The parallel and the serial compilation of the env step agree step for step.

Batches of at least PARALLEL_MIN_ENVS environments run the parallel kernel; smaller ones the
serial one. Both used to share one numba cache file, so whichever compiled first served both,
which hid a parallel compilation that dropped the step's writes to steps, reward and fin
commands (the episode never advanced). They now have cache files of their own, and this test
runs both in one process."""

from __future__ import annotations

import numpy as np
import pytest

from auv3d.envs.config import EnvConfig
from auv3d.envs.core import PARALLEL_MIN_ENVS, AUVBatch


def _run(n, config, steps=30):
    b = AUVBatch(n, "expert", config=config)
    for i in range(n):
        b.seed_env(i, 1000 + i)
        b.reset_env(i)
    acts = np.random.default_rng(3).uniform(-1, 1, (steps, PARALLEL_MIN_ENVS, 2))[:, :n]
    out = []
    for t in range(steps):
        b.step(acts[t])
        out.append((b.obs[:2].copy(), b.reward[:2].copy(), b.steps[:2].copy(), b.sim.x[:2].copy()))
    return b, out


@pytest.mark.parametrize("noise", [0.0, 1.0])
def test_parallel_batch_equals_serial_batch(noise):
    cfg = EnvConfig().replace(sensors={"noise": noise})
    par, a = _run(PARALLEL_MIN_ENVS, cfg)
    ser, b = _run(2, cfg)
    assert par._parallel and not ser._parallel
    assert np.all(par.steps == 30) and np.all(par.arrays.fin_cmd != 0)
    for (o1, r1, s1, x1), (o2, r2, s2, x2) in zip(a, b, strict=True):
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
        assert np.array_equal(s1, s2) and np.array_equal(x1, x2)
