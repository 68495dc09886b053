"""Instructions per env-step of the batched env, exact and noisy, counted by callgrind.

    python benchmarks/count_instructions.py [--version v0] [--noise 1] [--num-envs 256]
        [--steps 400] [--scenario expert] [--cache-dir /tmp/auv3d-generic]

Wall-clock figures on a shared VM move by 20 % from one minute to the next, which hides a
change of a few percent. Instruction counts do not move: this script runs the env under
valgrind's callgrind twice per setting, for 5 and for 5 + `steps` steps from the same reset,
and divides the difference by `steps * num_envs`, so imports, compilation and the reset
cancel. Everything the step costs is counted: the compiled kernel, the NumPy noise draws and
the Python around them.

Numba compiles for the host CPU by default, and valgrind stops on some of its instructions
(AVX-512 here); the counted runs therefore use ``NUMBA_CPU_NAME=generic`` and their own
numba cache (`--cache-dir`), filled by an uncounted first run. Counts are not times (an
atomic reference count is one instruction and tens of cycles), but the same code gives the
same count, so a change's effect is its difference, and the noisy/exact ratio of counts is a
stable proxy for the throughput ratio `auv3d bench --noise` measures.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

WARMUP_STEPS = 5

# Run inside valgrind: reset `num_envs` envs, step `steps` times with fixed random actions;
# the settings are `auv3d bench`'s (`bench_config`: exact, or every model on with latency).
_CHILD = """
import sys
import numba
import numpy as np
numba.set_num_threads(1)
from auv3d.envs.core import AUVBatch
from auv3d.studies.bench import bench_config
version, scenario, noise, num, steps = sys.argv[1], sys.argv[2], float(sys.argv[3]), \\
    int(sys.argv[4]), int(sys.argv[5])
batch = AUVBatch(num, scenario, None, bench_config(version, noise if noise > 0 else None))
for i in range(num):
    batch.seed_env(i, i)
    batch.reset_env(i)
actions = np.random.default_rng(0).uniform(-1, 1, (16, num, 2)).astype(np.float32)
for k in range(steps):
    batch.step(actions[k % 16])
"""


def _start(args: argparse.Namespace, noise: float, steps: int, counted: bool):
    """Start one child run (under callgrind when `counted`)."""
    env = {**os.environ, "NUMBA_CPU_NAME": "generic", "NUMBA_CACHE_DIR": args.cache_dir,
           "NUMBA_NUM_THREADS": "1"}  # fmt: skip
    cmd = [sys.executable, "-c", _CHILD, args.version, args.scenario, str(noise),
           str(args.num_envs), str(steps)]  # fmt: skip
    if counted:
        cmd = ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", *cmd]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip


def _finish(proc) -> int:
    """Wait for a child run; its instruction count (0 when it was not counted)."""
    _, err = proc.communicate()
    if proc.returncode != 0:
        lines = err.strip().splitlines() or ["(no output)"]
        raise SystemExit(f"error: a child run failed: {lines[-1]}")
    m = re.search(r"Collected : (\d+)", err)
    return int(m.group(1)) if m else 0


def per_step(args: argparse.Namespace, noise: float) -> float:
    """Instructions per env-step at `noise` (0: exact sensing). The two counted runs go side
    by side (one core each): counts do not depend on what else runs."""
    _finish(_start(args, noise, 1, counted=False))  # compile into the generic cache
    short = _start(args, noise, WARMUP_STEPS, counted=True)
    long = _start(args, noise, WARMUP_STEPS + args.steps, counted=True)
    n_short, n_long = _finish(short), _finish(long)
    if not (n_short and n_long):
        raise SystemExit("error: callgrind printed no instruction count")
    return (n_long - n_short) / (args.steps * args.num_envs)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--version", default="v0", choices=("v0", "v1"))
    ap.add_argument("--noise", type=float, default=1.0, help="noisy setting (> 0)")
    ap.add_argument("--num-envs", type=int, default=256)
    ap.add_argument("--steps", type=int, default=400, help="counted steps (decisions in v1)")
    ap.add_argument("--scenario", default="expert")
    ap.add_argument("--cache-dir", default=str(Path("/tmp") / "auv3d-generic-numba"))
    a = ap.parse_args()
    if shutil.which("valgrind") is None:
        raise SystemExit("error: valgrind is not installed (apt install valgrind)")
    if not (a.noise > 0 and a.num_envs >= 1 and a.steps >= 1):
        raise SystemExit("error: --noise must be > 0, --num-envs and --steps >= 1")
    exact = per_step(a, 0.0)
    noisy = per_step(a, a.noise)
    unit = "decision" if a.version == "v1" else "env-step"
    print(f"{a.version} {a.scenario}, {a.num_envs} envs, {a.steps} steps: instructions per "
          f"{unit}: exact {exact:,.0f}, noise {a.noise:g} {noisy:,.0f}, "
          f"exact/noisy {exact / noisy:.3f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
