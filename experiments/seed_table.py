"""Print the per-seed validation table of experiments/seabed.md from a terminal-guidance log.

    python experiments/seed_table.py encmix50-fs5 [--log experiments/terminal_seabed_gate.jsonl]

One row per seed and rule (alone first), one column per level, success / collision % to one
decimal, bold where success is below 95 % or collisions above 2 % (issue 25's limits). The
log's lines come from experiments/terminal.py; the last line of a (policy, rule, level) wins.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

LEVELS = ("intermediate", "proficient", "advanced", "expert", "traffic", "traffic_encounters",
          "terrain", "canyons_seamounts")  # fmt: skip


def _cell(success: float, collision: float) -> str:
    s = f"{success:.1f}" if success >= 95 else f"**{success:.1f}**"
    c = f"{collision:.1f}" if collision <= 2 else f"**{collision:.1f}**"
    return f"{s} / {c}"


def table(log: Path, name: str) -> str:
    rows: dict[tuple[str, str], dict[str, str]] = {}
    for line in log.read_text().splitlines():
        r = json.loads(line)
        m = re.search(rf"(^|/){re.escape(name)}/lambda[\d.]+_seed(\d+)/", r["policy"])
        if m is None:
            continue
        cells = rows.setdefault((r["rule"], m.group(2)), {})
        cells[r["scenario"]] = _cell(100 * r["success_rate"], 100 * r["collision_rate"])
    if not rows:
        raise SystemExit(f"{log}: no line for a run named {name!r}")
    out = ["| seed | rule | " + " | ".join(LEVELS) + " |", "|---" * (len(LEVELS) + 2) + "|"]
    for rule, seed in sorted(rows, key=lambda k: (k[0] != "none", k[0], int(k[1]))):
        label = "alone" if rule == "none" else f"`{rule}`"
        cells = rows[rule, seed]
        out.append(f"| {seed} | {label} | " + " | ".join(cells.get(lv, "-") for lv in LEVELS)
                   + " |")  # fmt: skip
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("name", help="the run's --name in experiments/run.py")
    ap.add_argument("--log", type=Path,
                    default=Path(__file__).parent / "terminal_seabed_gate.jsonl")  # fmt: skip
    args = ap.parse_args()
    print(table(args.log, args.name))


if __name__ == "__main__":
    main()
