"""Sonar throughput: 15 x 15-ray scans/s, single and batched, on two obstacle scenes.

    python benchmarks/bench_sonar.py [--json PATH] [--min-time SECONDS]

Scenes: (a) 8 random spheres (radius U(4, 10) m) ahead of each vehicle; (b) the 100-sphere
dead end of spec §8 with the vehicles inside and in front of the shell.
Baseline, measured in the same run: a straightforward NumPy implementation, one vehicle at a
time, vectorised over rays x spheres (rays rotated to NED, every sphere, no culling).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time

import numba
import numpy as np

from auv3d.sensors.sonar import (
    SonarConfig,
    pool_closeness_batch,
    ray_directions,
    scan,
    scan_batch,
    scan_kernel,
)
from auv3d.vehicle.rotations import Rzyx
from auv3d.world.obstacles import pad_obstacles


def _timeit(fn, min_time, repeats=5):
    """Calls/s of fn: the best of `repeats` windows of `min_time` s each (the machine is shared,
    and interference only ever slows a window down)."""
    fn()  # warm-up / compile
    best = 0.0
    for _ in range(repeats):
        n, t0 = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - t0) < min_time:
            fn()
            n += 1
        best = max(best, n / elapsed)
    return best


def numpy_scan(p, att, centers, radii, dirs_b, range_m):
    """Baseline: one vehicle, NumPy over (rays, spheres)."""
    d_n = dirs_b.reshape(-1, 3) @ Rzyx(*att).T
    oc = centers - p
    c2 = np.einsum("mk,mk->m", oc, oc) - radii**2
    if np.any(c2 <= 0.0):
        return np.zeros(dirs_b.shape[:2])
    b = d_n @ oc.T
    disc = b * b - c2
    with np.errstate(invalid="ignore"):
        t = b - np.sqrt(disc)
    t = np.where((disc >= 0.0) & (t >= 0.0), t, np.inf)
    return np.minimum(t.min(axis=1), range_m).reshape(dirs_b.shape[:2])


def deadend() -> tuple[np.ndarray, np.ndarray]:
    a = np.radians(np.linspace(-90.0, 90.0, 10))
    A, B = np.meshgrid(a, a, indexing="ij")
    R = 25.0
    c = np.stack([30 + R * np.cos(A) * np.cos(B), R * np.cos(A) * np.sin(B), -R * np.sin(A)], -1)
    return c.reshape(-1, 3), np.full(100, R * math.radians(20.0) / 2)


def make_scene(name: str, N: int, rng: np.random.Generator):
    """Positions (N, 3), attitudes (N, 3) and per-vehicle obstacle lists, vehicles outside."""
    p = np.empty((N, 3))
    att = np.empty((N, 3))
    fields = []
    for n in range(N):
        while True:
            att[n] = rng.uniform([-0.2, -0.35, -0.5], [0.2, 0.35, 0.5])
            if name == "random8":
                p[n] = rng.uniform(-50, 50, 3)
                c = p[n] + rng.uniform([5, -15, -15], [30, 15, 15], (8, 3))
                r = rng.uniform(4.0, 10.0, 8)
            else:
                c, r = deadend()
                p[n] = rng.uniform([5, -8, -8], [40, 8, 8])
            if np.all(np.linalg.norm(c - p[n], axis=1) > r + 1.0):
                break
        fields.append((c, r))
    return p, att, fields


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the records to this file")
    ap.add_argument(
        "--min-time", type=float, default=0.2, help="seconds per timing window (best of 5)"
    )
    args = ap.parse_args()
    T = args.min_time
    cfg = SonarConfig()
    dirs = ray_directions(cfg)
    rng = np.random.default_rng(0)
    threads = numba.get_num_threads()
    print(
        f"machine: {platform.machine()} {os.cpu_count()} CPUs, numba threads {threads}; "
        f"{cfg.n_rows}x{cfg.n_cols} rays, range {cfg.range_m} m"
    )
    records = []

    def record(what, scene, N, rate, n_threads, base=None):
        ratio = f"  ({rate / base:6.1f}x NumPy)" if base else ""
        print(f"  {what:<28s} N={N:5d} threads={n_threads}: {rate:12,.0f} scans/s{ratio}")
        records.append(
            {"what": what, "scene": scene, "num_envs": N, "scans_per_s": rate,
             "threads": n_threads, "ratio_vs_numpy": rate / base if base else None}
        )  # fmt: skip

    for scene in ("random8", "deadend100"):
        print(f"scene {scene}:")
        p1, att1, f1 = make_scene(scene, 64, rng)
        c0, r0 = f1[0]
        out1 = np.empty((cfg.n_rows, cfg.n_cols))
        ob1 = pad_obstacles(f1)
        # Mean over 64 poses, one vehicle at a time (scan cost depends on the pose).
        base = 64 * _timeit(
            lambda p1=p1, att1=att1, f1=f1: [
                numpy_scan(p1[n], att1[n], f1[n][0], f1[n][1], dirs, cfg.range_m)
                for n in range(64)
            ],
            T,
        )  # fmt: skip
        record("numpy baseline (per vehicle)", scene, 1, base, 1)
        rate = 64 * _timeit(
            lambda p1=p1, att1=att1, f1=f1: [scan(p1[n], att1[n], *f1[n], cfg) for n in range(64)],
            T,
        )
        record("scan (checked wrapper)", scene, 1, rate, 1, base)
        rate = 64 * _timeit(
            lambda p1=p1, att1=att1, ob1=ob1, out1=out1: [
                scan_kernel(ob1, n, p1[n], att1[n], dirs, cfg.range_m, out1)
                for n in range(64)
            ],
            T,
        )  # fmt: skip
        record("scan_kernel (compiled)", scene, 1, rate, 1, base)

        for N in (64, 1024):
            p, att, fields = make_scene(scene, N, rng)
            ob = pad_obstacles(fields)
            mask = np.ones(N, dtype=bool)
            out = np.empty((N, cfg.n_rows, cfg.n_cols))
            pooled = np.empty((N, *cfg.pooled_shape))
            reps = max(1, 4096 // N)

            def run(p=p, att=att, ob=ob, m=mask, o=out, reps=reps):
                for _ in range(reps):
                    scan_batch(ob, p, att, dirs, cfg.range_m, m, o)

            for n_threads in sorted({1, threads}):
                numba.set_num_threads(n_threads)
                rate = _timeit(run, T) * reps * N
                record("scan_batch", scene, N, rate, n_threads, base)
            numba.set_num_threads(threads)
            rate = _timeit(lambda o=out, q=pooled: pool_closeness_batch(o, cfg.range_m, 2, q), T)
            record("pool_closeness_batch", scene, N, rate * N, threads)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(records, f, indent=2)


if __name__ == "__main__":
    main()
