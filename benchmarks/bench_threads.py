"""Serial vs parallel env kernel by batch size, and numba's threading layers, idle or busy.

    python benchmarks/bench_threads.py [--sizes 1 4 16 64 256 1024] [--seconds 1]
                                       [--busy] [--json PATH]
    NUMBA_THREADING_LAYER=workqueue python benchmarks/bench_threads.py ...   # one layer a run

For each batch size N, env-steps/s of `AUVBatch.step` with random actions on `advanced`, once
with the serial kernel and once with the parallel one (the same compiled body, so the two
differ only in threading). `--busy` starts one spinning process per core minus one for the
measurement (a machine where other work holds a core), and stops it at the end. The serial
figure is the baseline of each row; the ratio says where the parallel kernel starts to win.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import time

import numba
import numpy as np

from auv3d.common.threads import threading_layer
from auv3d.envs.core import AUVBatch


def _spin() -> None:  # pragma: no cover - a load generator
    while True:
        pass


def rate(batch: AUVBatch, parallel: bool, seconds: float) -> float:
    batch._parallel = parallel
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (16, batch.num_envs, 2))
    for k in range(10):
        batch.step(actions[k % 16])
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        batch.step(actions[n % 16])
        n += 1
        if n % 16 == 0:  # keep episodes running: reset whoever finished
            for i in np.flatnonzero(batch.flags[:, 1] | batch.flags[:, 2]):
                batch.reset_env(i)
    return n * batch.num_envs / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 2, 4, 8, 16, 32, 64, 256, 1024])
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--busy", action="store_true", help="keep all cores but one busy")
    ap.add_argument("--json")
    args = ap.parse_args()
    spinners = []
    if args.busy:
        for _ in range(max(len(os.sched_getaffinity(0)) - 1, 1)):
            p = mp.Process(target=_spin, daemon=True)
            p.start()
            spinners.append(p)
    try:
        rows = []
        for n in args.sizes:
            batch = AUVBatch(n, "advanced")
            for i in range(n):
                batch.seed_env(i, i)
                batch.reset_env(i)
            serial = rate(batch, False, args.seconds)
            parallel = rate(batch, True, args.seconds)
            rows.append({"num_envs": n, "serial": serial, "parallel": parallel})
        layer = threading_layer()
        print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, load "
              f"{os.getloadavg()[0]:.2f}; numba threads {numba.get_num_threads()}, layer "
              f"{layer}; busy: {args.busy}")  # fmt: skip
        print(f"{'num_envs':>8s} {'serial':>12s} {'parallel':>12s} {'par/ser':>8s}")
        for r in rows:
            print(f"{r['num_envs']:8d} {r['serial']:12,.0f} {r['parallel']:12,.0f} "
                  f"{r['parallel'] / r['serial']:8.2f}")  # fmt: skip
    finally:
        for p in spinners:
            p.terminate()
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"layer": layer, "busy": args.busy, "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()
