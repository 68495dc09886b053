"""Compile numba's cache before `make test` (a fresh clone compiles ~80 s of kernels).

    python tests/warm_numba_cache.py serial     # resets, the serial step, the sonar, direct calls
    python tests/warm_numba_cache.py parallel   # the parallel kernels

The Makefile runs the two at once, one per core, so that the two pytest-xdist workers do
not both compile the same kernels; each writes numba's on-disk cache, which the tests then
load. Nothing here is a test.
"""

from __future__ import annotations

import sys

import numpy as np


def main() -> None:
    import numba

    from auv3d.envs.config import default_env_config
    from auv3d.envs.core import PARALLEL_MIN_ENVS, AUVBatch

    part = sys.argv[1] if len(sys.argv) > 1 else "serial"
    if part not in ("serial", "parallel"):
        raise SystemExit(f"usage: {sys.argv[0]} serial|parallel")
    n = 1 if part == "serial" else PARALLEL_MIN_ENVS
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    for version in ("v0", "v1"):
        batch = AUVBatch(n, "advanced", config=default_env_config(version))
        for i in range(n):
            batch.seed_env(i, i)
            batch.reset_env(i)
        for _ in range(3):
            batch.step(np.zeros((n, 2)))
    if part == "serial":
        _warm_direct_calls()
    if part == "parallel":
        from auv3d.sim.simulator import Simulator
        from auv3d.world.path import QPMIPath

        path = QPMIPath([[0, 0, 0], [50, 15, 5], [80, 5, -5], [120, 10, 0], [150, 0, 0]])
        sim = Simulator([path] * 4)
        sim.step(np.zeros((4, 2)))


def _warm_direct_calls() -> None:
    """Kernels the suite calls without the env's step (the replanner, the terrain tools, the
    autopilot's batch PID, the batched sonar, pooling and RK4), so that the serial part's core,
    free ~40 s before the parallel part ends, compiles them instead of the suite's workers.
    Called with the types the tests use (float64 arrays)."""
    from auv3d.analysis.evaluate import evaluate, load_controller
    from auv3d.sensors.sonar import pool_closeness_batch, ray_directions, scan_batch
    from auv3d.vehicle import dynamics as dy
    from auv3d.world.obstacles import pad_obstacles

    evaluate(load_controller("replanner"), "deadend_random", 1, 5000, record=False)
    evaluate(load_controller("autopilot"), "terrain", 1, 5000, record=False)
    n = 3
    ob = pad_obstacles([(np.array([[20.0, 0.0, 0.0]]), np.array([3.0]))] * n)
    dist = np.empty((n, 15, 15))
    scan_batch(ob, np.zeros((n, 3)), np.zeros((n, 3)), ray_directions(), 25.0,
               np.ones(n, dtype=np.bool_), dist)  # fmt: skip
    pool_closeness_batch(dist, 25.0, 2, np.empty((n, 8, 8)))
    model = dy.VehicleModel.of(None)
    x = np.zeros((n, 12))
    x[:, 6] = 1.5
    dy.rk4_batch(x, np.zeros((n, 3)), np.zeros((n, 3)), 0.1, model.coef, model.M_inv,
                 np.empty((n, 5, 12)), np.empty((n, 12)), np.zeros(n, dtype=np.bool_))  # fmt: skip


if __name__ == "__main__":
    main()
