"""Numba's workqueue workers bound to their own CPUs against left to the system, in one run:
the batched step (advanced, `--num-envs`, 2 threads, random actions), alternating the two
in fresh subprocesses so that neither order nor warm caches favour one.

    python benchmarks/ab_pinned_workers.py [--rounds 3] [--num-envs 4096] [--seconds 4]
        [--busy]

`--busy` keeps one core busy with another process throughout (a Python loop), the
busy-machine condition of issue 20. Prints one line per run and the medians.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys

CHILD = """
import sys
from auv3d.common.threads import set_threads
from auv3d.studies.bench import _batched
set_threads(2)
print(_batched("advanced", int(sys.argv[1]), float(sys.argv[2])))
"""


def run(pin: bool, num_envs: int, seconds: float) -> float:
    env = {**os.environ, "AUV3D_PIN": "1" if pin else "0"}
    out = subprocess.run([sys.executable, "-c", CHILD, str(num_envs), str(seconds)], env=env,
                         check=True, capture_output=True, text=True).stdout  # fmt: skip
    return float(out.split()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--num-envs", type=int, default=4096)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--busy", action="store_true", help="keep one core busy meanwhile")
    a = ap.parse_args()
    busy = (subprocess.Popen([sys.executable, "-c", "while True: pass"]) if a.busy
            else None)  # fmt: skip
    try:
        rates: dict[bool, list[float]] = {True: [], False: []}
        for r in range(a.rounds):
            for pin in (False, True) if r % 2 == 0 else (True, False):
                rates[pin].append(run(pin, a.num_envs, a.seconds))
                print(f"round {r + 1} {'pinned' if pin else 'unpinned'}: "
                      f"{rates[pin][-1]:,.0f} env-steps/s", flush=True)  # fmt: skip
    finally:
        if busy is not None:
            busy.kill()
    med = {k: statistics.median(v) for k, v in rates.items()}
    print(f"median: unpinned {med[False]:,.0f}, pinned {med[True]:,.0f}, "
          f"pinned / unpinned {med[True] / med[False]:.2f} "
          f"(advanced, N = {a.num_envs}, 2 threads{', one core busy' if a.busy else ''}; "
          f"load average {os.getloadavg()[0]:.2f} at the end)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
