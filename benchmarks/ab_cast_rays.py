"""A/B of the sonar's ray casting: another version of world/obstacles.py against this one.

    git show REV:src/auv3d/world/obstacles.py > /tmp/base_obstacles.py
    python benchmarks/ab_cast_rays.py /tmp/base_obstacles.py [--rounds 100]

Both `cast_rays` run, batched as `sonar.scan_batch` does (N = 256 vehicles), on the sphere
scenes of bench_sonar.py (8 random spheres; the 100-sphere dead end), in one process and
alternately (blocks of 5 calls, process CPU time, best block each): on a shared machine this
gives a ratio that full separate runs cannot. The readings must agree bit for bit.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange

sys.path.insert(0, str(Path(__file__).parent))
import auv3d.world.obstacles as this  # noqa: E402
from auv3d.sensors.sonar import SonarConfig, ray_directions  # noqa: E402
from bench_sonar import make_scene  # noqa: E402


def batched(cast):
    @njit(parallel=True)
    def scan_batch(ob, p, att, dirs, range_m, mask, out):
        for n in prange(p.shape[0]):
            if mask[n]:
                cast(ob, n, p[n], att[n], dirs, range_m, out[n])

    return scan_batch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base", help="path to the other version of obstacles.py")
    ap.add_argument("--rounds", type=int, default=100)
    args = ap.parse_args()
    spec = importlib.util.spec_from_file_location("base_obstacles", args.base)
    base = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(base)
    cfg = SonarConfig()
    dirs = ray_directions(cfg)
    rng = np.random.default_rng(0)
    mods = {"base": base, "this": this}
    runs = {k: batched(m.cast_rays) for k, m in mods.items()}
    print(f"numba threads {numba.get_num_threads()}, {cfg.n_rows}x{cfg.n_cols} rays")
    for scene in ("random8", "deadend100"):
        N = 256
        p, att, fields = make_scene(scene, N, rng)
        obs = {k: m.pad_obstacles(fields) for k, m in mods.items()}
        mask = np.ones(N, dtype=bool)
        outs = {k: np.empty((N, cfg.n_rows, cfg.n_cols)) for k in runs}
        for k in runs:
            runs[k](obs[k], p, att, dirs, cfg.range_m, mask, outs[k])
        if not np.array_equal(outs["base"], outs["this"]):
            raise SystemExit(f"{scene}: the two versions read different distances")
        best = dict.fromkeys(runs, 0.0)
        for _ in range(args.rounds):
            for k in runs:
                t0 = time.process_time()
                for _ in range(5):
                    runs[k](obs[k], p, att, dirs, cfg.range_m, mask, outs[k])
                best[k] = max(best[k], 5 * N / max(time.process_time() - t0, 1e-9))
        print(
            f"{scene}: base {best['base']:,.0f} scans/s, this {best['this']:,.0f} scans/s, "
            f"this/base = {best['this'] / best['base']:.3f}"
        )


if __name__ == "__main__":
    main()
