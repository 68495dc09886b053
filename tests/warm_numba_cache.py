"""Compile numba's cache before `make test` (a fresh clone compiles ~80 s of kernels).

    python tests/warm_numba_cache.py serial     # resets, the serial step, the sonar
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
    if part == "parallel":
        from auv3d.sim.simulator import Simulator
        from auv3d.world.path import QPMIPath

        path = QPMIPath([[0, 0, 0], [50, 15, 5], [80, 5, -5], [120, 10, 0], [150, 0, 0]])
        sim = Simulator([path] * 4)
        sim.step(np.zeros((4, 2)))


if __name__ == "__main__":
    main()
