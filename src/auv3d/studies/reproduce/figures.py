"""The report's figures: the curve fits against lambda_r, the trade-off front's series, and
every figure drawn from the results and the saved rollouts."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from auv3d.studies.reproduce.evaluations import level_average as _avg
from auv3d.studies.reproduce.paper import PAPER
from auv3d.studies.reproduce.tables import front_point as _front_point

__all__ = ["draw_figures", "fit_trends", "front_series", "timeseries_rollout"]


def _exp(x, a, b, c):
    return a * np.exp(b * x) + c


def fit_trends(lams, success, collision, error) -> dict:
    """The paper's fits: success quadratic, collision rate and error y = a e^{bx} + c."""
    from scipy.optimize import OptimizeWarning, curve_fit

    lams = np.asarray(lams, dtype=float)
    n = len(np.unique(lams))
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
    for fit in out.values():  # three parameters through three points: an exact interpolation
        fit["points"] = n
        fit["interpolates"] = n <= 3
    return out


def _trained_noise(label: str, res: dict) -> float:
    """The sensor noise a controller was trained at (metrics.json written before the field
    existed: read from the label, which says "trained at noise N")."""
    if res.get("trained_noise") is not None:
        return float(res["trained_noise"])
    marker = "trained at noise "
    return float(label.split(marker, 1)[1].split(",")[0]) if marker in label else 0.0


def front_series(r: dict) -> tuple[list[dict], list[dict]]:
    """The curves and points of figures/front.png from the results: one curve per family
    (v0 agents, v1 fixed-lambda agents if at least two, each conditioned agent's front),
    points for the paper's agents, the autopilot and a lone v1 fixed-lambda agent. Rates are
    fractions, errors in m; seed stds where there are at least two seeds."""
    q = r["quantitative"]

    def series(label, items):  # items: (lam, levels, {seed: levels} or None)
        items = sorted(items, key=lambda it: it[0])
        s = {"label": label, "lambda_r": [it[0] for it in items]}
        for k in ("error", "success", "collision"):
            s[k] = [_front_point(it[1])[k] for it in items]
        if all(it[2] and len(it[2]) >= 2 for it in items):
            for k in ("error", "success", "collision"):
                s[f"{k}_std"] = [float(np.std([_front_point(lv)[k] for lv in it[2].values()],
                                              ddof=1)) for it in items]  # fmt: skip
        return s

    curves, points = [], []
    fixed = [(lbl, res) for lbl, res in q.items() if lbl != "autopilot"
             and not res.get("conditioned") and res["lambda_r"] is not None]  # fmt: skip
    # A family: one task version trained at one sensor noise level (an agent trained on noise
    # is not a point of the exact-sensing family's front, though it shares version and lambda)
    families = sorted({(res["version"], _trained_noise(lbl, res)) for lbl, res in fixed})
    for version, noise in families:
        fam = [(res["lambda_r"], res, res.get("seeds")) for lbl, res in fixed
               if (res["version"], _trained_noise(lbl, res)) == (version, noise)]  # fmt: skip
        name = f"{version} agents" if len(fam) > 1 else f"{version} agent"
        if noise:
            name += f", trained at noise {noise:g}"
        s = series(name, fam)
        (curves if (version == "v0" and not noise) or len(fam) >= 2 else points).append(s)
    for label, fr in r.get("front", {}).items():
        items = [(lam, fr["shipped"][f"{lam:g}"],
                  {k: v[f"{lam:g}"] for k, v in fr["seeds"].items()} or None)
                 for lam in fr["lambdas"]]  # fmt: skip
        curves.append(series(label, items))
    paper = PAPER["quantitative"]
    lams = sorted(paper)
    scale = {"error": 1.0, "success": 0.01, "collision": 0.01}  # the paper's rates are in %
    points.append({"label": "paper (original code)", "lambda_r": lams,
                   **{k: [float(np.mean(paper[lam][k])) * f for lam in lams]
                      for k, f in scale.items()}})  # fmt: skip
    if "autopilot" in q:
        ap = _front_point(q["autopilot"])
        points.append({"label": "autopilot (LOS+PID)", "lambda_r": None,
                       **{k: [v] for k, v in ap.items()}})  # fmt: skip
    return curves, points


def timeseries_rollout(rollouts: list, results: dict):
    """The rollout the time-series figure shows: of the agents' runs that succeeded, the one
    with the lowest mean tracking error (a failed run shows a failure, not the controller);
    the autopilot's if no agent succeeded, else the first run."""

    def score(ro):
        label = ro.meta.get("label", "")
        m = results["path_following"].get(label, {}).get(ro.scenario, {})
        ok = bool(m.get("success_rate", ro.meta.get("success", False)))
        err = m.get("mean_tracking_error_m", float(np.mean(ro.tracking_error)))
        return (not ok, label == "autopilot", err)

    return min(rollouts, key=score) if rollouts else None


def draw_figures(results: dict, rollouts: dict, figs: Path) -> dict:
    """Every figure of the report into `figs`, the rollout figures from the saved rollouts;
    returns the trends fitted against lambda_r (None with fewer than three v0 agents) and the
    label of the controller of the time-series figure, for the captions."""
    from auv3d.analysis import plotting

    for sc, ros in rollouts.items():
        plotting.plot_trajectory_3d(ros, figs / f"{sc}_3d.png", title=sc)
    shown = timeseries_rollout(rollouts.get("test_path_current", []), results)
    if shown is not None:
        plotting.plot_timeseries(shown, figs / "test_path_current_timeseries.png")
    plotting.plot_timeseries_compare(rollouts["test_path"], figs / "test_path_compare.png")
    plotting.plot_sonar(rollouts["deadend"][0], figs / "sonar_deadend.png")
    plotting.plot_sector_weights(figs / "sector_weights.png")
    q = results["quantitative"]
    v0 = [(label, res) for label, res in q.items() if res.get("version") == "v0"
          and not res.get("conditioned") and res.get("lambda_r") is not None
          and not _trained_noise(label, res)]  # fmt: skip
    trends = None
    if len(v0) >= 3:
        lams = [res["lambda_r"] for _, res in v0]
        succ = [_avg(res, "success_rate") for _, res in v0]
        coll = [_avg(res, "collision_rate") for _, res in v0]
        err = [_avg(res, "mean_tracking_error_m") for _, res in v0]
        trends = fit_trends(lams, succ, coll, err)
        plotting.plot_lambda_fits(lams, succ, coll, err, trends, figs / "lambda_fits.png",
                                  paper=PAPER["quantitative"])  # fmt: skip
    rb = results["robustness"]
    plotting.plot_robustness(rb["settings"], rb["results"], figs / "robustness.png", rb["scenario"])
    curves, points = front_series(results)
    plotting.plot_front(curves, figs / "front.png", points=points)
    return {"trends": trends, "timeseries": shown.meta.get("label") if shown else None}
