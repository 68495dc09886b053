"""Vehicle-core throughput: batched RK4 vehicle-steps/s and closest-point queries/s.

    python benchmarks/bench_core.py [--json PATH]

Baseline, measured in the same run: the textbook NumPy matrix form (M^-1 (B tau - C nu - D nu
- g), J(eta)) integrated with RK4 one vehicle at a time, the way the original code worked.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numba
import numpy as np

from auv3d.sim.simulator import Simulator
from auv3d.vehicle import dynamics as dyn
from auv3d.vehicle.parameters import VehicleParams
from auv3d.world.path import SEARCH_AHEAD, SEARCH_BACK, SEARCH_SPACING, PathBatch, QPMIPath
from auv3d.world.scenarios import TEST_PATH_WAYPOINTS


def _timeit(fn, min_time=1.0):
    fn()  # warm-up / compile
    n, t0 = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - t0) < min_time:
        fn()
        n += 1
    return n / elapsed


def numpy_rk4(x, tau, v_c_n, h, p, M_inv):
    def f(x):
        eta, nu = x[:6], x[6:]
        rhs = (dyn.control_forces(nu, tau, p) - dyn.coriolis_matrix(nu, p) @ nu
               - dyn.damping_matrix(nu, p) @ nu - dyn.restoring_forces(eta, p))  # fmt: skip
        eta_dot = dyn.J(eta) @ nu
        eta_dot[:3] += v_c_n
        return np.concatenate([eta_dot, M_inv @ rhs])

    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the records to this file")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    model = dyn.VehicleModel.of(None)
    p = VehicleParams()
    threads = numba.get_num_threads()
    print(f"machine: {platform.machine()} {os.cpu_count()} CPUs, numba threads {threads}")
    records = []

    x1 = np.zeros(12)
    x1[6] = 1.5
    tau1 = np.array([10.0, 0.1, -0.05])
    vc1 = np.array([0.3, 0.1, 0.0])
    base = _timeit(lambda: numpy_rk4(x1, tau1, vc1, 0.1, p, model.M_inv), 0.5)
    print(f"baseline NumPy matrix-form RK4, one vehicle: {base:12,.0f} vehicle-steps/s")
    records.append({"what": "numpy_rk4", "num_envs": 1, "steps_per_s": base, "threads": 1})

    for N in (1, 64, 1024):
        x = np.tile(x1, (N, 1)) + 0.01 * rng.standard_normal((N, 12))
        tau = np.tile(tau1, (N, 1))
        vc = np.tile(vc1, (N, 1))
        work, out, fin = np.zeros((N, 5, 12)), np.empty((N, 12)), np.empty(N, dtype=bool)
        args_ = (x, tau, vc, 0.1, model.coef, model.M_inv, work, out, fin)
        reps = max(1, 20000 // N)

        def run(args_=args_, reps=reps):
            for _ in range(reps):
                dyn.rk4_batch(*args_)

        rate = _timeit(run) * reps * N
        print(f"rk4_batch         N={N:5d}: {rate:12,.0f} vehicle-steps/s  ({rate / base:7.0f}x)")
        records.append({"what": "rk4_batch", "num_envs": N, "steps_per_s": rate,
                        "threads": threads})  # fmt: skip

    path = QPMIPath(TEST_PATH_WAYPOINTS)
    for N in (64, 1024):
        sim = Simulator([path] * N)
        for i in range(N):
            x0 = np.zeros(12)
            x0[:3] = path.position(rng.uniform(0, 100)) + rng.normal(0, 2, 3)
            x0[5], x0[6] = path.direction_angles(0)[0], 1.5
            sim.reset(i, x0)
        cmd = np.zeros((N, 2))
        reps = max(1, 20000 // N)

        def run_sim(sim=sim, cmd=cmd, reps=reps):
            for _ in range(reps):
                sim.step(cmd)

        rate = _timeit(run_sim) * reps * N
        print(f"Simulator.step    N={N:5d}: {rate:12,.0f} vehicle-steps/s  ({rate / base:7.0f}x)"
              "  [actuators + RK4 + current + closest point + guidance]")  # fmt: skip
        records.append({"what": "simulator_step", "num_envs": N, "steps_per_s": rate,
                        "threads": threads})  # fmt: skip

    pb = PathBatch([path] * 1024)
    u = rng.uniform(0, path.length, 1024)
    pts = path.position(u) + rng.normal(0, 3, (1024, 3))
    guess = np.clip(u + rng.normal(0, 0.3, 1024), 0, path.length)
    out = np.empty(1024)
    rate = _timeit(lambda: pb.closest(pts, guess, out)) * 1024
    one = _timeit(lambda: path.closest(pts[0], guess[0]), 0.5)
    print(
        f"closest point, batched 1024: {rate:12,.0f} queries/s; single call {one:10,.0f}/s"
        f"  (window [-{SEARCH_BACK}, +{SEARCH_AHEAD}] m, samples every {SEARCH_SPACING} m)"
    )
    records.append({"what": "closest_batch", "num_envs": 1024, "steps_per_s": rate,
                    "threads": threads})  # fmt: skip
    records.append({"what": "closest_single", "num_envs": 1, "steps_per_s": one, "threads": 1})
    if args.json:
        with open(args.json, "w") as f:
            json.dump(records, f, indent=2)


if __name__ == "__main__":
    main()
