"""Run the lines of a queue file (arguments of experiments/run.py) with at most --jobs at a
time, one thread each; lines appended while it runs are picked up, so the queue can grow.

    python experiments/pool.py QUEUE [--jobs 2]      (stop it with Ctrl-C; runs resume)
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("queue")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    logs = ROOT / "runs" / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    started: set[str] = set()
    running: list[subprocess.Popen] = []
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "NUMBA_NUM_THREADS": "1"}
    while True:
        running = [p for p in running if p.poll() is None]
        lines = [ln.strip() for ln in Path(a.queue).read_text().splitlines()]
        todo = [ln for ln in lines if ln and not ln.startswith("#") and ln not in started]
        while todo and len(running) < a.jobs:
            line = todo.pop(0)
            started.add(line)
            name = re.sub(r"[^A-Za-z0-9.=_-]+", "_", line)[:150]
            cmd = [sys.executable, str(ROOT / "experiments" / "run.py"), *shlex.split(line),
                   "--threads", "1"]  # fmt: skip
            with open(logs / f"{name}.log", "w") as out:
                running.append(subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=out,
                                                stderr=subprocess.STDOUT))  # fmt: skip
            print(time.strftime("%H:%M:%S"), "started", line, flush=True)
        time.sleep(5)


if __name__ == "__main__":
    sys.exit(main())
