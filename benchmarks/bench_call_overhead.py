"""What one compiled step costs before it computes anything: the call into numba with the
step's 15 struct arguments (their arrays unboxed on every call), against the step itself.

    python benchmarks/bench_call_overhead.py [--calls 20000]

N = 1 (the single Gymnasium env's batch), advanced level, zero actions; both through the
compiled entry point the env uses (`auv3d.envs.core._entry_point`), so numba's type dispatch
is not counted. Prints microseconds per call.
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np
from numba import njit

from auv3d.envs.core import AUVBatch, _entry_point, _step_serial


@njit
def _empty(action, s, vc, k, M_inv, pa, g, ob, sn, e, ep, c, nv, nc, al):
    return 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20000)
    n = ap.parse_args().calls
    b = AUVBatch(1, "advanced")
    b.seed_env(0, 0)
    b.reset_env(0)
    e = b.arrays
    args = b._kernel_args(np.zeros((1, 2)))  # what AUVBatch._step_once passes
    _empty(*args)
    empty, step = _entry_point(_empty, args), _entry_point(_step_serial, args)

    def one_step():
        step(*args)
        if e.flags[0].any():  # an episode that ended starts again
            b.reset_env(0)

    for _ in range(100):
        one_step()
    t_empty = timeit.timeit(lambda: empty(*args), number=n) / n * 1e6
    t_step = timeit.timeit(one_step, number=n) / n * 1e6
    print(f"empty compiled call with the step's arguments: {t_empty:.1f} us; "
          f"the step (resets included): {t_step:.1f} us")  # fmt: skip


if __name__ == "__main__":
    main()
