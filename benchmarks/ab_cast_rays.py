"""A/B of the sonar's ray casting: another version of world/obstacles.py against this one.

    git show REV:src/auv3d/world/obstacles.py > /tmp/base_obstacles.py
    python benchmarks/ab_cast_rays.py /tmp/base_obstacles.py [--rounds 100]

Both `cast_rays` run, batched as `sonar.scan_batch` does (N = 256 vehicles), on the sphere
scenes of bench_sonar.py (8 random spheres; the 100-sphere dead end), in one process and
alternately (blocks of 5 calls, process CPU time, best block each): on a shared machine this
gives a ratio that full separate runs cannot. The readings must agree bit for bit.

Position bias: in one process, the version compiled and run first measured up to 1.5x
faster than the same source run second (2026-12-23; the same file as base and this read
0.68x and, in the other order, 1.50x). So each comparison runs twice, in two processes, once
with each version first, and the ratio reported is the geometric mean of the two, in which
the bias cancels. Both versions are compiled from their files, not read from numba's cache.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange

sys.path.insert(0, str(Path(__file__).parent))
import auv3d.world.obstacles as this_module  # noqa: E402
from auv3d.sensors.sonar import SonarConfig, ray_directions  # noqa: E402
from bench_sonar import make_scene  # noqa: E402

SCENES = ("random8", "deadend100")


def _load(name: str, path: str):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def batched(cast):
    @njit(parallel=True)
    def scan_batch(ob, p, att, dirs, range_m, mask, out):
        for n in prange(p.shape[0]):
            if mask[n]:
                cast(ob, n, p[n], att[n], dirs, range_m, out[n])

    return scan_batch


def measure(base_path: str, first: str, rounds: int) -> dict:
    """{scene: {"base": scans/s, "this": scans/s}}, with `first` compiled and run first."""
    paths = {"base": base_path, "this": this_module.__file__}
    order = (first, "this" if first == "base" else "base")
    mods = {k: _load(f"{k}_obstacles", paths[k]) for k in order}
    cfg = SonarConfig()
    dirs = ray_directions(cfg)
    rng = np.random.default_rng(0)
    runs = {k: batched(m.cast_rays) for k, m in mods.items()}
    result = {}
    for scene in SCENES:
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
        for _ in range(rounds):
            for k in runs:
                t0 = time.process_time()
                for _ in range(5):
                    runs[k](obs[k], p, att, dirs, cfg.range_m, mask, outs[k])
                best[k] = max(best[k], 5 * N / max(time.process_time() - t0, 1e-9))
        result[scene] = best
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base", help="path to the other version of obstacles.py")
    ap.add_argument("--rounds", type=int, default=100)
    ap.add_argument("--first", choices=("base", "this"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.first:  # one order, in this process (the parent runs both)
        print(json.dumps(measure(args.base, args.first, args.rounds)))
        return
    print(f"numba threads {numba.get_num_threads()}, {SonarConfig().n_rows}x"
          f"{SonarConfig().n_cols} rays; each version first in one of two processes")  # fmt: skip
    runs = {}
    for first in ("base", "this"):
        cmd = [sys.executable, __file__, args.base, "--rounds", str(args.rounds), "--first", first]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True)
        runs[first] = json.loads(out.stdout.strip().splitlines()[-1])
    for scene in SCENES:
        ratios = {f: runs[f][scene]["this"] / runs[f][scene]["base"] for f in runs}
        print(f"{scene}: this/base = {ratios['base']:.3f} (base first), "
              f"{ratios['this']:.3f} (this first); geometric mean "
              f"{math.sqrt(ratios['base'] * ratios['this']):.3f}")  # fmt: skip


if __name__ == "__main__":
    main()
