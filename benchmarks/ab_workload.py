"""A fixed env workload to compare two source trees: K steps of an N-env `advanced` batch with
seeded random actions, serial (NUMBA_NUM_THREADS=1).

Timing (interleave runs of the two trees on a busy machine; best of 3 after 20 warm-up steps):

    NUMBA_NUM_THREADS=1 PYTHONPATH=src python benchmarks/ab_workload.py 64 300 --time

Instruction counts, which a busy machine does not disturb (one warm-up run first fills the
numba cache; (count(600) - count(100)) / (500 N) is the cost of one env-step):

    NUMBA_NUM_THREADS=1 PYTHONPATH=src valgrind --tool=callgrind \\
        --callgrind-out-file=cg_64_600.out python benchmarks/ab_workload.py 64 600

The last line prints a checksum of the observations: the same for two trees that compute the
same numbers.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from auv3d.envs.core import AUVBatch

N, K = int(sys.argv[1]), int(sys.argv[2])
timed = "--time" in sys.argv[3:]
batch = AUVBatch(N, "advanced")
for i in range(N):
    batch.seed_env(i, 100 + i)
    batch.reset_env(i)
actions = np.random.default_rng(0).uniform(-1, 1, (K, N, 2))


def run() -> None:
    for k in range(K):
        _, _, terminated, truncated = batch.step(actions[k])
        for i in np.flatnonzero(terminated | truncated):
            batch.reset_env(i)


if timed:
    for k in range(20):
        batch.step(actions[k])
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        run()
        walls.append(time.perf_counter() - t0)
    print(f"env-steps/s {N * K / min(walls):,.0f}")
else:
    run()
print("checksum", float(np.abs(batch.obs).sum()))
