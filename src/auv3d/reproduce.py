"""`auv3d reproduce`: the paper's evaluation in one command, into a self-contained report.

    auv3d reproduce [--agents agents/] [--out report/] [--episodes 100] [--seed 1000]

For every agent in ``--agents`` (folders holding policy.json/policy.npz; their lambda_r is read
from the training summary) and the LOS+PID autopilot baseline:

* the quantitative table: intermediate, proficient, advanced, expert, ``episodes`` each (the
  same seeded episodes for every controller), success/collision rates with 95 % Wilson
  intervals and the mean tracking error, beside the paper's Table 3;
* success, collision and error against lambda_r with the paper's fits (quadratic, exponential);
* pure path following on test_path without and with current (ideal, perturbed, disturbance
  sensitivity), beside the paper's Table 4;
* the qualitative tests (horizontal, vertical, dead end) as 3D figures, time series, the sonar
  image of the dead end and the sector weighting beta_oa.

Everything is written to ``--out``: report.md, metrics.json, figures/*.png, rollouts/*.npz.
"""

from __future__ import annotations

import html
import json
import math
import re
import time
import warnings
from pathlib import Path

import numpy as np

from auv3d.evaluate import AutopilotPolicy, evaluate

__all__ = ["PAPER", "discover_agents", "reproduce"]

LEVEL_SCENARIOS = ("intermediate", "proficient", "advanced", "expert")
QUALITATIVE = ("horizontal", "vertical", "deadend")

# Havenstrøm et al. (2020), Table 3 (rates in %) and Table 4 (tracking error in m).
PAPER = {
    "quantitative": {
        0.9: {"success": (68, 66, 62, 52), "collision": (16, 28, 34, 38),
              "error": (1.67, 2.91, 3.14, 3.09)},
        0.5: {"success": (100, 100, 86, 59), "collision": (0, 0, 8, 36),
              "error": (1.97, 3.76, 4.44, 4.33)},
        0.1: {"success": (65, 68, 45, 54), "collision": (0, 0, 0, 3),
              "error": (3.98, 6.15, 7.91, 7.33)},
    },
    # ideal, perturbed [m], disturbance sensitivity as published [%] (for 0.5 the published 81 %
    # does not follow from 0.54 and 0.81 m, which give 50 %; we print what the paper prints)
    "path_following": {0.9: (0.45, 0.52, 15), 0.5: (0.54, 0.81, 81), 0.1: (1.64, 3.95, 141)},
}  # fmt: skip


def discover_agents(folder: str | Path) -> list[tuple[str, float | None, object]]:
    """(label, lambda_r, policy) for every policy folder below `folder`, sorted by lambda_r."""
    from auv3d.policy import load_policy

    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"agents folder not found: {folder}")
    agents = []
    for js in sorted(folder.rglob("policy.json")):
        policy = load_policy(js.parent)
        lam = policy.meta.get("training", {}).get("lambda_r")
        label = f"λ_r={lam:g}" if lam is not None else js.parent.name
        if any(a[0] == label for a in agents):  # keep labels unique: they key the tables
            label = f"{label} ({js.parent.relative_to(folder)})"
        agents.append((label, lam, policy))
    if not agents:
        raise ValueError(f"{folder}: no policy folders (policy.json + policy.npz) found")
    return sorted(agents, key=lambda a: -(a[1] if a[1] is not None else -1))


def _exp(x, a, b, c):
    return a * np.exp(b * x) + c


def fit_trends(lams, success, collision, error) -> dict:
    """The paper's fits: success quadratic, collision rate and error y = a e^{bx} + c."""
    from scipy.optimize import OptimizeWarning, curve_fit

    lams = np.asarray(lams, dtype=float)
    out = {"success": {"model": "a x^2 + b x + c",
                       "params": np.polyfit(lams, success, 2).tolist()}}  # fmt: skip
    for name, y in (("collision", collision), ("error", error)):
        y = np.asarray(y, dtype=float)
        try:
            with warnings.catch_warnings():  # three points fit exactly: no covariance, no matter
                warnings.simplefilter("ignore", OptimizeWarning)
                p, _ = curve_fit(_exp, lams, y, p0=(max(y.max() - y.min(), 1e-3), 1.0, y.min()),
                                 maxfev=20000)  # fmt: skip
            out[name] = {"model": "a exp(b x) + c", "params": p.tolist()}
        except (RuntimeError, ValueError) as exc:
            out[name] = {"model": "a exp(b x) + c", "params": None, "error": str(exc)}
    return out


def _pct(x: float) -> str:
    return f"{100 * x:.0f}"


def reproduce(agents_dir: str | Path = "agents", out: str | Path = "report", episodes: int = 100,
              seed: int = 1000, echo=print, progress: bool = True) -> dict:  # fmt: skip
    from tqdm import tqdm

    from auv3d import plotting

    t0 = time.perf_counter()
    out = Path(out)
    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    agents = discover_agents(agents_dir)
    controllers = [*agents, ("autopilot", None, AutopilotPolicy())]
    jobs = [(c, s) for c in controllers for s in LEVEL_SCENARIOS]
    jobs += [(c, s) for c in controllers for s in ("test_path", "test_path_current", *QUALITATIVE)]
    results: dict = {"quantitative": {}, "path_following": {}, "qualitative": {}}
    rollouts: dict = {}
    bar = tqdm(jobs, desc="reproduce", unit="eval", disable=not progress)
    for (label, lam, policy), sc in bar:
        bar.set_postfix_str(f"{label} {sc}")
        if sc in LEVEL_SCENARIOS:
            m, _ = evaluate(policy, sc, episodes, seed, record=False)
            results["quantitative"].setdefault(label, {"lambda_r": lam})[sc] = m
        else:
            m, ros = evaluate(policy, sc, 1, seed, record=True)
            ro = ros[0]
            ro.meta["label"] = label
            ro.save(
                out / "rollouts" / f"{sc}_{label.replace('=', '').replace('λ_r', 'lambda')}.npz"
            )
            rollouts.setdefault(sc, []).append(ro)
            key = "path_following" if sc.startswith("test_path") else "qualitative"
            results[key].setdefault(label, {"lambda_r": lam})[sc] = m
    bar.close()

    # Figures, all drawn from the saved rollouts
    for sc, ros in rollouts.items():
        plotting.plot_trajectory_3d(ros, figs / f"{sc}_3d.png", title=sc)
    for ro in rollouts["test_path_current"][:1]:
        plotting.plot_timeseries(ro, figs / "test_path_current_timeseries.png")
    plotting.plot_timeseries_compare(rollouts["test_path"], figs / "test_path_compare.png")
    deadend = rollouts["deadend"][0]
    plotting.plot_sonar(deadend, figs / "sonar_deadend.png")
    plotting.plot_sector_weights(figs / "sector_weights.png")
    lam_agents = [(label, lam) for label, lam, _ in agents if lam is not None]
    trends = None
    if len(lam_agents) >= 3:
        lams = [lam for _, lam in lam_agents]
        q = results["quantitative"]

        def avg(label, key):
            return float(np.mean([q[label][s][key] for s in LEVEL_SCENARIOS]))

        succ = [avg(lbl, "success_rate") for lbl, _ in lam_agents]
        coll = [avg(lbl, "collision_rate") for lbl, _ in lam_agents]
        err = [avg(lbl, "mean_tracking_error_m") for lbl, _ in lam_agents]
        trends = fit_trends(lams, succ, coll, err)
        plotting.plot_lambda_fits(lams, succ, coll, err, trends, figs / "lambda_fits.png",
                                  paper=PAPER["quantitative"])  # fmt: skip
    results["trends"] = trends
    results["wall_time_s"] = time.perf_counter() - t0
    (out / "metrics.json").write_text(json.dumps(results, indent=2, default=float) + "\n")
    md = _report(results, episodes, seed)
    (out / "report.md").write_text(md)
    (out / "report.html").write_text(markdown_to_html(md, "auv3d reproduction report"))
    echo(f"wrote {out}/report.md, report.html, metrics.json, figures/ and rollouts/ in "
         f"{results['wall_time_s']:.0f} s")  # fmt: skip
    return results


def _report(r: dict, episodes: int, seed: int) -> str:
    lines = [
        "# Reproduction of Havenstrøm, Rasheed & San (2020)",
        "",
        f"Generated by `auv3d reproduce` in {r['wall_time_s']:.0f} s. Every controller flies the "
        f"same {episodes} episodes per level (episode i seeded {seed} + i), deterministically. "
        "Rates in %, with 95 % Wilson intervals; tracking error = mean over time of "
        "sqrt(e² + h²), averaged over episodes. The paper's numbers (Tables 3 and 4) stand beside "
        "ours; the paper's agents were trained and evaluated with the original code, whose "
        "defects (spec §10) this implementation does not repeat, so the numbers compare "
        "behaviour, not bit-identical set-ups.",
        "",
        "## Quantitative results",
        "",
        "| controller | metric | " + " | ".join(LEVEL_SCENARIOS) + " | avg. |",
        "|---|---|" + "---|" * (len(LEVEL_SCENARIOS) + 1),
    ]
    for label, res in r["quantitative"].items():
        lam = res["lambda_r"]
        paper = PAPER["quantitative"].get(lam) if lam is not None else None
        rows = (
            ("success_rate", "success", _pct),
            ("collision_rate", "collision", _pct),
            ("mean_tracking_error_m", "error", lambda v: f"{v:.2f}"),
        )
        for key, name, fmt in rows:
            vals = [res[s][key] for s in LEVEL_SCENARIOS]
            cells = []
            for s, v in zip(LEVEL_SCENARIOS, vals, strict=True):
                cell = fmt(v)
                if key != "mean_tracking_error_m":
                    lo, hi = res[s][key.replace("rate", "ci95")]
                    cell += f" [{_pct(lo)}–{_pct(hi)}]"
                cells.append(cell)
            row = f"| {label} | {name} | " + " | ".join(cells) + f" | {fmt(np.mean(vals))} |"
            lines.append(row)
            if paper is not None:
                p = paper["success" if name == "success" else name]
                pf = (lambda v: f"{v:.0f}") if name != "error" else (lambda v: f"{v:.2f}")
                lines.append(f"| paper {label} | {name} | " + " | ".join(pf(v) for v in p)
                             + f" | {pf(np.mean(p))} |")  # fmt: skip
    if r.get("trends"):
        lines += ["", "### Trends against λ_r (averages over the four levels)", ""]
        for name, t in r["trends"].items():
            params = (
                ("fit failed: " + t.get("error", ""))
                if t["params"] is None
                else ", ".join(f"{k} = {v:.4g}" for k, v in zip("abc", t["params"], strict=True))
            )
            lines.append(f"* {name}: y = {t['model']}; {params}")
        lines += ["", "![trends](figures/lambda_fits.png)"]
    lines += ["", "## Pure path following (test_path)", "",
              "| controller | ideal [m] | perturbed [m] | disturbance sensitivity | success "
              "(ideal, perturbed) | paper ideal | paper perturbed | paper sensitivity |",
              "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for label, res in r["path_following"].items():
        a = res["test_path"]["mean_tracking_error_m"]
        b = res["test_path_current"]["mean_tracking_error_m"]
        sens = (b - a) / a if a > 0 else math.nan
        ok = ", ".join(f"{res[s]['success_rate']:.0f}" for s in ("test_path", "test_path_current"))
        paper = PAPER["path_following"].get(res["lambda_r"])
        pcells = f"{paper[0]:.2f} | {paper[1]:.2f} | {paper[2]} %" if paper else "– | – | –"
        lines.append(f"| {label} | {a:.2f} | {b:.2f} | {100 * sens:.0f} % | {ok} | {pcells} |")
    lines += ["", "![test path](figures/test_path_3d.png)",
              "![test path with current](figures/test_path_current_3d.png)",
              "![tracking errors](figures/test_path_compare.png)",
              "![time series](figures/test_path_current_timeseries.png)", "",
              "## Qualitative tests", "",
              "| controller | " + " | ".join(QUALITATIVE) + " |",
              "|---|" + "---|" * len(QUALITATIVE)]  # fmt: skip
    for label, res in r["qualitative"].items():
        cells = []
        for s in QUALITATIVE:
            m = res[s]
            end = ", ".join(m["end_reasons"])
            cells.append(f"{end}; clearance {m['min_clearance_m']:.1f} m, "
                         f"error {m['mean_tracking_error_m']:.1f} m")  # fmt: skip
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", *(f"![{s}](figures/{s}_3d.png)" for s in QUALITATIVE), ""]
    lines.append(
        "The dead end is the closed shell of the updated spec §8 (101 spheres of radius "
        "R·Δ/√2 on an 18° grid): no 1 m safety sphere fits through it, so a controller that "
        "holds the path collides and only one that turns back out of the opening escapes. "
        "(The original's 20° grid of R·Δ/2 spheres left 1.76 m gaps on its diagonals.)"
    )
    lines += [
        "",
        "![sonar](figures/sonar_deadend.png)",
        "![weights](figures/sector_weights.png)",
        "",
    ]
    return "\n".join(lines)


def _inline(text: str) -> str:
    text = html.escape(text, quote=False)
    text = re.sub(r"!\[([^\]]*)\]\(([^)]+)\)", r'<img alt="\1" src="\2">', text)
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
    return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", text)


def markdown_to_html(md: str, title: str) -> str:
    """The small Markdown subset the report uses (headings, tables, lists, images, paragraphs)
    as one self-contained HTML page; the figures stay beside it in figures/."""
    body, table, items = [], [], []

    def flush():
        if table:
            rows = [r for r in table if not set(r.replace("|", "").strip()) <= set("-: ")]
            cells = [[c.strip() for c in r.strip().strip("|").split("|")] for r in rows]
            head = "".join(f"<th>{_inline(c)}</th>" for c in cells[0])
            rest = "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>"
                           for r in cells[1:])  # fmt: skip
            body.append(f"<table><tr>{head}</tr>{rest}</table>")
            table.clear()
        if items:
            body.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in items) + "</ul>")
            items.clear()

    for line in md.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        if line.startswith("* "):
            items.append(line[2:])
            continue
        flush()
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{_inline(line[level:].strip())}</h{level}>")
        elif line.strip():
            body.append(f"<p>{_inline(line)}</p>")
    flush()
    style = (
        "body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;"
        "padding:3px 8px;text-align:right}img{max-width:100%;display:block;margin:1em 0}"
    )
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
            f"</title><style>{style}</style></head><body>\n" + "\n".join(body)
            + "\n</body></html>\n")  # fmt: skip
