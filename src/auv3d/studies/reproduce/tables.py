"""The report's tables, as Markdown lines, from the results dict (metrics.json) alone."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from auv3d.studies.escape import escape_cell
from auv3d.studies.reproduce.evaluations import level_average as _avg
from auv3d.studies.reproduce.paper import LEVEL_SCENARIOS, METRICS, PAPER, PATH_TESTS

__all__ = [
    "agents_table",
    "front_point",
    "front_table",
    "heldout_line",
    "heldout_table",
    "path_following_table",
    "quantitative_table",
    "retrain_table",
    "robustness_table",
    "seabed_table",
    "seed_stats",
    "summary_table",
]


def _pct(x: float) -> str:
    return f"{100 * x:.0f}"


def seed_stats(seeds: dict, scenarios, key: str):
    """Mean and std (ddof=1) over seeds of `key` per scenario and of its scenario average."""
    vals = np.array([[res[s][key] for s in scenarios] for res in seeds.values()], dtype=float)
    avg = vals.mean(axis=1)
    return vals.mean(axis=0), vals.std(axis=0, ddof=1), float(avg.mean()), float(avg.std(ddof=1))


def _pm(mean: float, std: float, rate: bool) -> str:
    return f"{100 * mean:.0f} ± {100 * std:.0f}" if rate else f"{mean:.2f} ± {std:.2f}"


def front_point(levels: dict) -> dict:
    """A controller's point on the front: its level averages (rates as fractions, m)."""
    return {"error": _avg(levels, "mean_tracking_error_m"),
            "success": _avg(levels, "success_rate"),
            "collision": _avg(levels, "collision_rate")}  # fmt: skip


def quantitative_table(q: dict, key: str) -> list[str]:
    """Markdown rows of one metric's table (`key`: ``success_rate``, ``collision_rate`` or
    ``mean_tracking_error_m``): per controller the shipped agent (rates with Wilson
    intervals) and, below it, the mean ± std over its seeds (where at least two); then the
    paper's Table 3, once, at every lambda_r it published."""
    name = dict(METRICS)[key]
    rate = key != "mean_tracking_error_m"

    def fmt(v):
        return _pct(v) if rate else f"{v:.2f}"

    lines = ["| controller | " + " | ".join(LEVEL_SCENARIOS) + " | avg. |",
             "|---|" + "---|" * (len(LEVEL_SCENARIOS) + 1)]  # fmt: skip
    for label, res in q.items():
        vals = [res[s][key] for s in LEVEL_SCENARIOS]
        cells = []
        for s, v in zip(LEVEL_SCENARIOS, vals, strict=True):
            cell = fmt(v)
            if rate:
                lo, hi = res[s][key.replace("rate", "ci95")]
                cell += f" [{_pct(lo)}–{_pct(hi)}]"
            cells.append(cell)
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {fmt(np.mean(vals))} |")
        seeds = res.get("seeds") or {}
        if len(seeds) >= 2:
            mean, std, amean, astd = seed_stats(seeds, LEVEL_SCENARIOS, key)
            lines.append(f"| {label}, mean ± std over {len(seeds)} seeds | "
                         + " | ".join(_pm(m, s, rate) for m, s in zip(mean, std, strict=True))
                         + f" | {_pm(amean, astd, rate)} |")  # fmt: skip
    pf = (lambda v: f"{v:.0f}") if rate else (lambda v: f"{v:.2f}")
    for lam, paper in PAPER["quantitative"].items():
        p = paper[name]
        lines.append(f"| paper λ_r={lam:g} | " + " | ".join(pf(v) for v in p)
                     + f" | {pf(np.mean(p))} |")  # fmt: skip
    return lines


def path_following_table(pf: dict) -> list[str]:
    lines = ["| controller | ideal [m] | perturbed [m] | disturbance sensitivity | success "
             "(ideal, perturbed) | paper ideal | paper perturbed | paper sensitivity |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip

    def sens(a, b):
        return (b - a) / a if a > 0 else math.nan

    for label, res in pf.items():
        a = res["test_path"]["mean_tracking_error_m"]
        b = res["test_path_current"]["mean_tracking_error_m"]
        ok = ", ".join(f"{res[s]['success_rate']:.0f}" for s in PATH_TESTS)
        paper = PAPER["path_following"].get(res["lambda_r"])
        pcells = f"{paper[0]:.2f} | {paper[1]:.2f} | {paper[2]} %" if paper else "– | – | –"
        lines.append(
            f"| {label} | {a:.2f} | {b:.2f} | {100 * sens(a, b):.0f} % | {ok} | {pcells} |"
        )
        seeds = res.get("seeds") or {}
        if len(seeds) >= 2:
            ea = np.array([s["test_path"]["mean_tracking_error_m"] for s in seeds.values()])
            eb = np.array([s["test_path_current"]["mean_tracking_error_m"] for s in seeds.values()])
            ss = np.array([sens(x, y) for x, y in zip(ea, eb, strict=True)])
            ok = ", ".join(f"{sum(s[t]['success_rate'] for s in seeds.values()):.0f}/{len(seeds)}"
                           for t in PATH_TESTS)  # fmt: skip
            cells = [_pm(v.mean(), v.std(ddof=1), rate) for v, rate in
                     ((ea, False), (eb, False), (ss, True))]  # fmt: skip
            lines.append(f"| {label}, mean ± std over {len(seeds)} seeds | {cells[0]} | "
                         f"{cells[1]} | {cells[2]} % | {ok} | – | – | – |")  # fmt: skip
    return lines


def front_table(label: str, fr: dict) -> list[str]:
    """A lambda-conditioned agent's front: per lambda_r, the shipped policy's success per
    level and its averages, the mean ± std over seeds and the paper at the same lambda_r."""
    seeds = fr.get("seeds") or {}
    n = len(seeds)
    head = ("| λ_r | " + " | ".join(f"success {s}" for s in LEVEL_SCENARIOS)
            + " | success avg. | collision avg. | error avg. [m] |")  # fmt: skip
    cols = len(LEVEL_SCENARIOS) + 4
    if n >= 2:
        head += f" success, {n} seeds | collision, {n} seeds | error [m], {n} seeds |"
        cols += 3
    head += " paper success / collision / error |"
    lines = [f"{label}, evaluated with λ_r fixed at each value (observed by the policy):", "",
             head, "|" + "---|" * (cols + 1)]  # fmt: skip
    for lam in fr["lambdas"]:
        res = fr["shipped"][f"{lam:g}"]
        row = f"| {lam:g} | " + " | ".join(_pct(res[s]["success_rate"]) for s in LEVEL_SCENARIOS)
        row += (f" | {_pct(_avg(res, 'success_rate'))} | {_pct(_avg(res, 'collision_rate'))} | "
                f"{_avg(res, 'mean_tracking_error_m'):.2f} |")  # fmt: skip
        if n >= 2:
            per = {k: v[f"{lam:g}"] for k, v in seeds.items()}
            for key, _ in METRICS:
                *_, m, s = seed_stats(per, LEVEL_SCENARIOS, key)
                row += f" {_pm(m, s, key != 'mean_tracking_error_m')} |"
        p = PAPER["quantitative"].get(lam)
        row += (f" {np.mean(p['success']):.0f} / {np.mean(p['collision']):.0f} / "
                f"{np.mean(p['error']):.2f} |" if p else " – |")  # fmt: skip
        lines.append(row)
    return lines


def _clearance(v: float) -> str:
    return f"{v:.1f} m" if math.isfinite(v) else "–"


def robustness_table(rb: dict) -> list[str]:
    """Per controller and sensor setting: success % on the truth and on the estimate,
    collision %, and the navigation and reachable bounds % of the same episodes (– under
    exact sensing)."""
    settings = rb["settings"]
    lines = ["| controller | " + " | ".join(f"setting {s}" for s in settings) + " |",
             "|---|" + "---|" * len(settings)]  # fmt: skip
    for label, ms in rb["results"].items():
        cells = []
        for s, m in zip(settings, ms, strict=True):
            bound = (
                "–"
                if s == "0"
                else (f"{_pct(m['navigation_bound'])} ({_pct(m['reachable_bound'])})")
            )
            cells.append(f"{_pct(m['success_rate'])} ({_pct(m['estimate_success_rate'])}) / "
                         f"{_pct(m['collision_rate'])} / {bound}")  # fmt: skip
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("Cells: success % (success on the vehicle's estimate %) / collision % / "
                 "navigation bound % (reachable bound %: the final error across the path under "
                 "the 0.87 m the end-of-path rule leaves of the 1 m success radius).")  # fmt: skip
    return lines


def seabed_table(sb: dict) -> list[str]:
    """Per controller: success / collision % on each seabed and traffic level and test, and
    where the seabed is followed the altitude error, mean / max [m]."""
    cols = [*sb["levels"], *sb["tests"]]
    lines = ["| controller | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for label, res in sb["results"].items():
        cells = []
        for sc in cols:
            m = res[sc]
            cell = f"{_pct(m['success_rate'])} / {_pct(m['collision_rate'])}"
            if m.get("mean_altitude_error_m") is not None:
                cell += f" ({m['mean_altitude_error_m']:.1f} / {m['max_altitude_error_m']:.1f} m)"
            cells.append(cell)
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("Cells: success % / collision %, and over the seabed (altitude error mean / "
                 "max [m]) in brackets.")  # fmt: skip
    return lines


def heldout_table(h: dict) -> list[str]:
    """Held-out scenarios: one row per file, one column per controller (end reason and
    minimum clearance), then success and collision rates per controller over all files."""
    ctrl = h["controllers"]
    lines = ["| scenario | " + " | ".join(ctrl) + " |", "|---|" + "---|" * len(ctrl)]
    for f in h["files"]:
        cells = []
        for c in ctrl:
            m = h["results"][f][c]
            reason = ", ".join(m["end_reasons"])
            cells.append(f"{reason}, clearance {_clearance(m['min_clearance_m'])}")
        lines.append(f"| {Path(f).stem} | " + " | ".join(cells) + " |")
    n = len(h["files"])
    for key, name in (("success_rate", "success"), ("collision_rate", "collision")):
        cells = []
        for c in ctrl:
            k = round(sum(h["results"][f][c][key] for f in h["files"]))
            cells.append(f"{_pct(k / n)} % ({k}/{n})")
        lines.append(f"| **{name} rate** | " + " | ".join(cells) + " |")
    return lines


def _fmt_s(v) -> str:
    return f"{v:.0f} s" if isinstance(v, (int, float)) and math.isfinite(v) else "–"


def agents_table(agents: list[dict]) -> list[str]:
    """Every agent's folder, version, lambda_r, seeds, training budgets and wall times."""
    lines = [
        "| agent | folder | version | λ_r | seeds (count: names) | training budget [env steps] | "
        "seeds' budgets [env steps] | training wall time | seeds' training wall time (sum) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for a in agents:
        lam = "–" if a["lambda_r"] is None else f"{a['lambda_r']:g}"
        if a["conditioned"]:
            lam = f"conditioned (single-λ tests at {lam})"
        steps = f"{a['total_steps']:,}" if a["total_steps"] is not None else "–"
        seeds = f"{len(a['seeds'])} ({', '.join(a['seeds'])})" if a["seeds"] else "0"
        budgets = ", ".join(f"{v:,}" if v is not None else "–"
                            for v in a.get("seeds_total_steps") or []) or "–"  # fmt: skip
        walls = f"{_fmt_s(a['wall_time_s'])} | {_fmt_s(a['seeds_wall_time_s'])}"
        lines.append(f"| {a['label']} | `{a['folder']}` | {a['version']} | {lam} | {seeds} | "
                     f"{steps} | {budgets} | {walls} |")  # fmt: skip
    return lines


def retrain_table(rt: dict) -> list[str]:
    """The retraining runs of `reproduce --train`: agent, seed, steps, wall time, folder."""
    lines = ["| agent | seed | steps | wall time | run folder |", "|---|---|---|---|---|"]
    for run in rt["runs"]:
        lines.append(f"| {run['agent']} | {run['seed']} | {run['total_steps']:,} | "
                     f"{_fmt_s(run['wall_time_s'])} | `{run['out']}` |")  # fmt: skip
    return lines


def summary_table(r: dict) -> str:
    """The headline table (success / collision per level, tracking error, path following,
    dead end) for every controller beside the paper, from a results dict (metrics.json)."""
    head = ("| controller | success % (int / prof / adv / exp) | collision % (avg) | "
            "tracking error [m] (avg) | test_path ideal / current [m] | dead end |")  # fmt: skip
    lines = [head, "|---|---|---|---|---|---|"]
    pf, ql = r["path_following"], r["qualitative"]
    for label, res in r["quantitative"].items():
        succ = " / ".join(_pct(res[s]["success_rate"]) for s in LEVEL_SCENARIOS)
        coll = _pct(_avg(res, "collision_rate"))
        err = f"{_avg(res, 'mean_tracking_error_m'):.2f}"
        if res.get("seeds") and len(res["seeds"]) >= 2:
            seeds = res["seeds"].values()
            ps = [np.mean([lv[s]["success_rate"] for s in LEVEL_SCENARIOS]) for lv in seeds]
            pc = [np.mean([lv[s]["collision_rate"] for s in LEVEL_SCENARIOS]) for lv in seeds]
            pe = [np.mean([lv[s]["mean_tracking_error_m"] for s in LEVEL_SCENARIOS])
                  for lv in seeds]  # fmt: skip
            n = len(ps)
            succ += f" (avg {_pct(np.mean(ps))} ± {_pct(np.std(ps, ddof=1))} over {n} seeds)"
            coll += f" ({_pct(np.mean(pc))} ± {_pct(np.std(pc, ddof=1))})"
            err += f" ({np.mean(pe):.2f} ± {np.std(pe, ddof=1):.2f})"
        p = pf[label]
        tp = (f"{p['test_path']['mean_tracking_error_m']:.2f} / "
              f"{p['test_path_current']['mean_tracking_error_m']:.2f}")  # fmt: skip
        de = escape_cell(r, label) or ", ".join(ql[label]["deadend"]["end_reasons"])
        lines.append(f"| {label} | {succ} | {coll} | {err} | {tp} | {de} |")
    for lam, paper in PAPER["quantitative"].items():
        pp = PAPER["path_following"][lam]
        lines.append(
            f"| paper λ_r={lam:g} | " + " / ".join(f"{v:.0f}" for v in paper["success"])
            + f" | {np.mean(paper['collision']):.0f} | {np.mean(paper['error']):.2f} | "
            f"{pp[0]:.2f} / {pp[1]:.2f} | escaped |"
        )  # fmt: skip
    return "\n".join(lines) + "\n"


def heldout_line(h: dict | None) -> str:
    """One line for the README: how many held-out scenarios each controller succeeded in."""
    if not h:
        return "No held-out scenarios were flown.\n"
    n = len(h["files"])
    counts = [f"{c} {round(sum(h['results'][f][c]['success_rate'] for f in h['files']))}"
              for c in h["controllers"]]  # fmt: skip
    return f"Held-out scenarios succeeded in, of {n}: " + "; ".join(counts) + ".\n"
