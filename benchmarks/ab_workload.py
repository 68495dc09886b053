"""A fixed env workload for instruction counts (callgrind), which a busy machine does not
disturb: K steps of an N-env `advanced` batch with seeded random actions, serial.

    NUMBA_NUM_THREADS=1 PYTHONPATH=src valgrind --tool=callgrind \\
        --callgrind-out-file=cg_new_64_600.out python benchmarks/ab_workload.py 64 600

Run it for K = 100 and K = 600 on both source trees (after one warm-up run that fills the
numba cache); (count(600) - count(100)) / (500 N) is the cost of one env-step, without the
start-up both runs share. The last line prints a checksum of the observations: the same for
two trees that compute the same numbers.
"""

from __future__ import annotations

import sys

import numpy as np

from auv3d.envs.core import AUVBatch

N, K = int(sys.argv[1]), int(sys.argv[2])
batch = AUVBatch(N, "advanced")
for i in range(N):
    batch.seed_env(i, 100 + i)
    batch.reset_env(i)
actions = np.random.default_rng(0).uniform(-1, 1, (K, N, 2))
for k in range(K):
    _, _, terminated, truncated = batch.step(actions[k])
    for i in np.flatnonzero(terminated | truncated):
        batch.reset_env(i)
print("checksum", float(np.abs(batch.obs).sum()))
