"""Issue 20's speed table: the code at a base revision against this checkout, same commands,
interleaved in one run, every figure as a user gets it (CLI defaults unless a row names
`--threads`).

    python benchmarks/before_after.py [--base 2a65aee] [--rounds 2] [--out benchmarks/measured]

The base revision's `src/` is exported to a temporary folder (`git archive`, kept for the
next run with its numba cache) and run with
the same interpreter and packages through ``PYTHONPATH``; each round runs every row for the
base and then for this checkout, back to back, so drift of the machine hits both alike. Writes
``before_after.json`` (every measurement) and ``before_after.md`` (medians, ratio new/base,
the load average before each row) into `--out`.

Rows: training throughput at 2 and 1 threads (`auv3d bench --train`); the thread count the
default gives the second of two back-to-back `auv3d bench` runs; the single env, raw and
through `gymnasium.make`; the batched env at N = 4096 on advanced and the dead end;
the noisy/exact step ratio; and the batched env with one core kept busy by another process
against idle.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SINGLE = r"""
import json, sys, time
import numpy as np, gymnasium as gym
import auv3d
from auv3d.envs.gym_env import PathColav3dEnv

def rate(env, seconds=3.0):
    env.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (4096, 2)).astype(np.float32)
    for k in range(500):
        _, _, te, tr, _ = env.step(acts[k])
        if te or tr:
            env.reset()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for k in range(256):
            _, _, te, tr, _ = env.step(acts[(n + k) % 4096])
            if te or tr:
                env.reset()
        n += 256
    return n / (time.perf_counter() - t0)

raw = PathColav3dEnv("advanced")
made = gym.make("auv3d/PathColav3d-v0", scenario="advanced")
print(json.dumps({"raw": rate(raw), "gym.make": rate(made)}))
"""

SPIN = "while True: pass"


def run(src: Path, args: list[str], tmp: Path) -> list[dict] | dict:
    env = dict(os.environ, PYTHONPATH=str(src))
    out = tmp / "out.json"
    out.unlink(missing_ok=True)
    if args[0] == "-c":
        res = subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True,
                             check=True, timeout=1200)  # fmt: skip
        return json.loads(res.stdout.strip().splitlines()[-1])
    subprocess.run([sys.executable, "-m", "auv3d", *args, "--json", str(out)], env=env,
                   capture_output=True, text=True, check=True, timeout=1200)  # fmt: skip
    return json.loads(out.read_text())


def _train(threads: int):
    def row(src: Path, tmp: Path) -> dict[str, float]:
        rec = run(src, ["bench", "--train", "--preset", "default", "--train-steps", "50000",
                        "--threads", str(threads)], tmp)  # fmt: skip
        return {f"training, {threads} thread(s) [env-steps/s]": rec[0]["env_steps_per_s"]}

    return row


BENCH = ["bench", "--scenario", "advanced", "--num-envs", "1024", "--seconds", "2"]


def _default_threads(src: Path, tmp: Path) -> dict[str, float]:
    first, second = run(src, BENCH, tmp), run(src, BENCH, tmp)
    return {
        "default threads, first of two `auv3d bench`": first[1]["threads"],
        "default threads, second of two `auv3d bench`": second[1]["threads"],
    }


def _single(src: Path, tmp: Path) -> dict[str, float]:
    single = run(src, ["-c", SINGLE], tmp)
    return {"single env, raw [steps/s]": single["raw"],
            "single env, gymnasium.make [steps/s]": single["gym.make"]}  # fmt: skip


def _batched(src: Path, tmp: Path) -> dict[str, float]:
    recs = run(src, ["bench", "--scenario", "advanced", "deadend", "--num-envs", "4096",
                     "--threads", "2"], tmp)  # fmt: skip
    b = {x["scenario"]: x["steps_per_s"] for x in recs if x["mode"] == "batched"}
    return {
        "batched advanced, N = 4096, 2 threads [env-steps/s]": b["advanced"],
        "batched dead end, N = 4096, 2 threads [env-steps/s]": b["deadend"],
        "dead end / advanced": b["deadend"] / b["advanced"],
    }


def _noisy(src: Path, tmp: Path) -> dict[str, float]:
    noisy = run(src, ["bench", "--noise", "1", "--scenario", "advanced", "--num-envs", "1024",
                      "--threads", "2"], tmp)  # fmt: skip
    return {"noisy / exact step, advanced N = 1024, 2 threads": noisy[0]["ratio"]}


def _busy(src: Path, tmp: Path) -> dict[str, float]:
    idle = run(src, BENCH, tmp)[1]["steps_per_s"]
    spinner = subprocess.Popen([sys.executable, "-c", SPIN])
    try:
        time.sleep(1.0)
        busy = run(src, BENCH, tmp)[1]["steps_per_s"]
    finally:
        spinner.kill()
        spinner.wait()
    return {
        "advanced N = 1024, idle, default threads [env-steps/s]": idle,
        "advanced N = 1024, one core busy, default threads [env-steps/s]": busy,
        "one core busy / idle": busy / idle,
    }


ROWS = (_train(2), _train(1), _default_threads, _single, _batched, _noisy, _busy)


def export(rev: str) -> Path:
    """`src/` of `rev`, exported once into the temporary folder and kept there, so that
    numba's cache beside it spares later runs the base's compilation."""
    sha = subprocess.run(["git", "rev-parse", rev], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.strip()  # fmt: skip
    dest = Path(tempfile.gettempdir()) / f"auv3d-base-{sha[:12]}"
    if not (dest / "src").is_dir():
        dest.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(["git", "archive", sha, "src"], cwd=ROOT,
                                 capture_output=True, check=True).stdout  # fmt: skip
        subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest / "src"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="2a65aee", help="revision to compare against")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "measured"))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, list[dict]] = {"base": [], "new": []}
    loads: list[float] = []
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        srcs = {"base": export(args.base), "new": ROOT / "src"}
        for k in range(args.rounds):
            figures: dict[str, dict] = {"base": {}, "new": {}}
            for row in ROWS:  # base and new back to back, row by row
                for label, src in srcs.items():
                    loads.append(os.getloadavg()[0])
                    figures[label].update(row(src, tmp))
            for label in srcs:
                results[label].append(figures[label])
            print(f"round {k + 1}/{args.rounds} done", flush=True)
    (out / "before_after.json").write_text(json.dumps(
        {"base": args.base, "cpus": len(os.sched_getaffinity(0)), "load_averages": loads,
         "results": results}, indent=2) + "\n")  # fmt: skip
    lines = [
        f"Base {args.base} against this checkout, {args.rounds} interleaved rounds, medians; "
        f"{len(os.sched_getaffinity(0))} CPUs, load average before the rounds "
        f"{min(loads):.2f}-{max(loads):.2f}. `python benchmarks/before_after.py`.",
        "",
        "| what | base | new | new / base |",
        "|---|---|---|---|",
    ]
    for key in results["new"][0]:
        b = statistics.median(r[key] for r in results["base"])
        n = statistics.median(r[key] for r in results["new"])
        fmt = (lambda v: f"{v:,.0f}") if max(b, n) >= 100 else (lambda v: f"{v:.2f}")
        lines.append(f"| {key} | {fmt(b)} | {fmt(n)} | {n / b:.2f} |")
    (out / "before_after.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
