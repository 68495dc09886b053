"""Tables from experiments/log.jsonl: one row per (name, lambda_r), mean ± std over seeds.

python experiments/summarize.py [--log experiments/log.jsonl] [--names a b ...] [--runs]
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

LEVELS = ("intermediate", "proficient", "advanced", "expert")


def load(log: str | Path) -> list[dict]:
    rows = {}
    for line in Path(log).read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            rows[(r["name"], r["lambda_r"], r["seed"])] = r  # a rerun replaces its row
    return list(rows.values())


def _ms(values, pct=True) -> str:
    v = np.asarray(values, dtype=float) * (100 if pct else 1)
    fmt = "{:.0f}" if pct else "{:.2f}"
    if len(v) == 1:
        return fmt.format(v[0])
    return f"{fmt.format(v.mean())} ± {fmt.format(v.std(ddof=1))}"


def table(rows: list[dict], names=None, per_run: bool = False) -> str:
    groups = defaultdict(list)
    for r in rows:
        if names and r["name"] not in names:
            continue
        if not all(s in r["validation"] for s in LEVELS):  # a trap-only row (--traps)
            continue
        key = (r["name"], r["lambda_r"]) if not per_run else (r["name"], r["lambda_r"], r["seed"])
        groups[key].append(r)
    head = (
        "| experiment | λ_r | seeds | success % (int/prof/adv/exp) | mean success % | "
        "mean collision % | error [m] | median final distance [m] | train [s] |"
    )
    out = [head, "|---|---|---|---|---|---|---|---|---|"]
    for key, rs in sorted(groups.items(), key=lambda kv: (kv[0][0], -kv[0][1])):
        per_level = " / ".join(
            _ms([r["validation"][s]["success_rate"] for r in rs]) for s in LEVELS
        )
        fd = [np.mean([r["validation"][s]["median_final_distance_m"] for s in LEVELS])
              for r in rs]  # fmt: skip
        out.append(
            f"| {key[0]} | {key[1]:g} | {','.join(str(r['seed']) for r in rs)} | {per_level} | "
            f"{_ms([r['mean_success'] for r in rs])} | {_ms([r['mean_collision'] for r in rs])} | "
            f"{_ms([r['mean_error_m'] for r in rs], False)} | {_ms(fd, False)} | "
            f"{np.mean([r['train_wall_s'] for r in rs]):.0f} |"
        )
    return "\n".join(out)


TRAPS = ("deadend_random", "traps", "heldout_traps")


def traps_table(rows: list[dict], names=None) -> str:
    """Success / collision % on the trap scenarios (``validation_extra``), mean ± std over
    seeds, for the rows that have them."""
    groups = defaultdict(list)
    for r in rows:
        if "validation_extra" in r and (not names or r["name"] in names):
            groups[(r["name"], r["lambda_r"])].append(r)
    head = "| experiment | λ_r | seeds | " + " | ".join(
        f"{s} success % | {s} collision %" for s in TRAPS) + " |"  # fmt: skip
    out = [head, "|---|---|---|" + "---|---|" * len(TRAPS)]
    for key, rs in sorted(groups.items()):
        cells = []
        for s in TRAPS:
            vals = [r["validation_extra"][s] for r in rs if s in r["validation_extra"]]
            cells += [_ms([v["success_rate"] for v in vals]) if vals else "–",
                      _ms([v["collision_rate"] for v in vals]) if vals else "–"]  # fmt: skip
        seeds = ",".join(str(r["seed"]) for r in rs)
        out.append(f"| {key[0]} | {key[1]:g} | {seeds} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def ablation(rows: list[dict], names: list[str], lambda_r: float = 0.5,
             levels=("intermediate", "expert")) -> str:  # fmt: skip
    """Success / collision / tracking error at `levels`, mean ± std over seeds, per name."""
    head = (
        "| experiment | seeds | "
        + " | ".join(f"{lv} success % | {lv} collision % | {lv} error [m]" for lv in levels)
        + " |"
    )
    out = [head, "|---|---|" + "---|" * (3 * len(levels))]
    for name in names:
        rs = [r for r in rows if r["name"] == name and r["lambda_r"] == lambda_r]
        if not rs:
            continue
        cells = []
        for lv in levels:
            cells += [
                _ms([r["validation"][lv]["success_rate"] for r in rs]),
                _ms([r["validation"][lv]["collision_rate"] for r in rs]),
                _ms([r["validation"][lv]["mean_tracking_error_m"] for r in rs], False),
            ]
        out.append(f"| {name} | {len(rs)} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--log", default=str(Path(__file__).parent / "log.jsonl"))
    ap.add_argument("--names", nargs="*")
    ap.add_argument("--runs", action="store_true", help="one row per run")
    ap.add_argument(
        "--ablation",
        action="store_true",
        help="intermediate and expert columns for --names, in that order",
    )
    ap.add_argument("--traps", action="store_true", help="the trap scenarios' columns")
    a = ap.parse_args()
    if a.traps:
        print(traps_table(load(a.log), a.names))
    elif a.ablation:
        print(ablation(load(a.log), a.names or []))
    else:
        print(table(load(a.log), a.names, a.runs))


if __name__ == "__main__":
    main()
