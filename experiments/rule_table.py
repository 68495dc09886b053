"""Per-group tables of a terminal.py log: success / collision % of each seed under each rule,
and the mean over the seeds, one row per (rule), one column per (setting, scenario).

    PYTHONPATH=src python experiments/rule_table.py experiments/terminal_clutter.jsonl \
        [--seed 5000] [--group agents/v1/lambda0.5]

A group is a policy folder whose `seeds/seed<k>` were evaluated (the policy path up to
"/seeds/"); the last line for a (policy, rule, setting, scenario, seed, episodes) counts.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log")
    ap.add_argument("--seed", type=int, default=5000)
    ap.add_argument("--group", nargs="*", default=None)
    args = ap.parse_args()
    rows = {}
    with open(args.log) as f:
        for line in f:
            r = json.loads(line)
            if r["seed"] == args.seed:
                rows[r["policy"], r["rule"], r["setting"], r["scenario"], r["episodes"]] = r
    cells: dict = defaultdict(lambda: defaultdict(dict))  # group -> (rule, col) -> seed -> r
    for (pol, rule, setting, sc, n), r in rows.items():
        group, _, seed = pol.partition("/seeds/")
        cells[group][rule, (setting, sc, n)][seed] = r
    for group in sorted(cells):
        if args.group and group not in args.group:
            continue
        by = cells[group]
        rules = sorted({k[0] for k in by}, key=len)
        cols = sorted({k[1] for k in by})
        print(f"\n### {group} (seeds {args.seed} + i)\n")
        print("| rule | " + " | ".join(f"{sc} @ {s} ({n})" for s, sc, n in cols) + " |")
        print("|---|" + "---|" * len(cols))
        for rule in rules:
            out = []
            for col in cols:
                seeds = by.get((rule, col), {})
                if not seeds:
                    out.append("–")
                    continue
                s = [100 * seeds[k]["success_rate"] for k in sorted(seeds)]
                c = [100 * seeds[k]["collision_rate"] for k in sorted(seeds)]
                per = ", ".join(f"{a:.0f}/{b:.1f}" for a, b in zip(s, c, strict=True))
                out.append(f"{per} (mean {np.mean(s):.1f} / {np.mean(c):.2f})")
            print(f"| {rule} | " + " | ".join(out) + " |")


if __name__ == "__main__":
    main()
