"""studies/reproduce: curve fits, agent discovery (v0/v1 layout, seeds), the tables from known
numbers, the front figure, held-out scenarios and the report end to end (also with --train) on
a tiny budget."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest

from auv3d.cli import main
from auv3d.policies.policy import policy_digest
from auv3d.studies.reproduce import (
    PAPER,
    discover_agents,
    fit_trends,
    front_series,
    front_table,
    heldout_table,
    quantitative_table,
    reproduce,
)

LEVELS = ("intermediate", "proficient", "advanced", "expert")


def test_fits_recover_known_parameters():
    lams = np.array([0.1, 0.3, 0.5, 0.7, 0.9])
    success = 0.2 * lams**2 - 0.5 * lams + 0.9
    collision = 0.05 * np.exp(2.5 * lams) + 0.01
    error = 8.0 * np.exp(-1.5 * lams) + 0.5
    fits = fit_trends(lams, success, collision, error)
    np.testing.assert_allclose(fits["success"]["params"], [0.2, -0.5, 0.9], atol=1e-9)
    np.testing.assert_allclose(fits["collision"]["params"], [0.05, 2.5, 0.01], rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(fits["error"]["params"], [8.0, -1.5, 0.5], rtol=1e-4)


# --------------------------------------------------------------------------------------------
# Tiny policies: one exported untrained network per kind, copied under other names (with
# another training summary, resealed: policy_sha256 covers every field of policy.json)
# --------------------------------------------------------------------------------------------


def _env_config(kind: str, max_steps: int = 60):
    from auv3d.envs.config import EnvConfig, default_env_config

    if kind == "v0":
        return EnvConfig().replace(episode={"max_steps": max_steps})
    cfg = default_env_config("v1").replace(episode={"max_steps": max_steps})
    if kind == "conditioned":
        cfg = cfg.replace(observation={"lambda_r": True}, reward={"lambda_r_range": [0.1, 0.9]})
    return cfg


@pytest.fixture(scope="module")
def templates(tmp_path_factory):
    """kind -> a policy folder; short episodes (max_steps 60) keep every evaluation cheap."""
    from stable_baselines3 import PPO

    from auv3d.envs.vec_env import AUVVecEnv
    from auv3d.policies.policy import export_policy

    root = tmp_path_factory.mktemp("templates")
    out = {}
    for k, kind in enumerate(("v0", "v1", "conditioned")):
        cfg = _env_config(kind)
        env = AUVVecEnv(2, "beginner", config=cfg, seed=0)
        model = PPO("MlpPolicy", env, n_steps=8, batch_size=16, seed=k, device="cpu",
                    policy_kwargs={"net_arch": [8]})  # fmt: skip
        out[kind] = export_policy(model, root / kind, {"lambda_r": 0.5}, env_config=cfg)
    return out


def _place(template, folder, **training):
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(template / "policy.npz", folder / "policy.npz")
    meta = json.loads((template / "policy.json").read_text())
    meta["training"] = {**meta["training"], **training}
    meta["policy_sha256"] = policy_digest(folder / "policy.npz", meta)
    (folder / "policy.json").write_text(json.dumps(meta))
    return folder


def _layout(root, templates, seeds=2):
    """v0 agents at 0.9, 0.5, 0.1, a v1 fixed agent at 0.5 and a v1 conditioned one, each
    with `seeds` seeds (seed0 the shipped one)."""
    agents = [("v0", f"lambda{lam}", "v0", lam) for lam in (0.9, 0.5, 0.1)]
    agents += [("v1", "lambda0.5", "v1", 0.5), ("v1", "conditioned", "conditioned", 0.5)]
    for version, name, kind, lam in agents:
        for k in range(seeds):
            _place(templates[kind], root / version / name / "seeds" / f"seed{k}",
                   lambda_r=lam, seed=k, total_steps=1000 + k, wall_time_s=10.0 + k)  # fmt: skip
        _place(templates[kind], root / version / name, lambda_r=lam, seed=0, total_steps=1000,
               wall_time_s=10.0)  # fmt: skip
    return root


def test_discover_agents_flat_layout_and_errors(tmp_path, templates):
    with pytest.raises(FileNotFoundError):
        discover_agents(tmp_path / "missing")
    with pytest.raises(ValueError, match="no policy folders"):
        discover_agents(tmp_path)
    for lam in (0.1, 0.9, 0.5):  # the old layout: <folder>/<name>/policy.json
        _place(templates["v0"], tmp_path / f"lambda{lam}", lambda_r=lam)
    agents = discover_agents(tmp_path)
    assert [a[1] for a in agents] == [0.9, 0.5, 0.1]
    assert [a.label for a in agents] == ["v0 λ_r=0.9", "v0 λ_r=0.5", "v0 λ_r=0.1"]
    assert all(a.version == "v0" and a.seeds == () for a in agents)


def test_discover_agents_versions_and_seeds(tmp_path, templates):
    _layout(tmp_path, templates, seeds=3)
    # seeds sort naturally; a v1 policy below a folder of another name keeps its own version
    _place(templates["v0"], tmp_path / "v0" / "lambda0.9" / "seeds" / "seed10", lambda_r=0.9)
    _place(templates["v1"], tmp_path / "experimental" / "lambda0.3", lambda_r=0.3)
    agents = discover_agents(tmp_path)
    assert [a.label for a in agents] == ["v0 λ_r=0.9", "v0 λ_r=0.5", "v0 λ_r=0.1",
                                         "v1 λ_r=0.5", "v1 λ_r=0.3", "v1 conditioned"]  # fmt: skip
    by = {a.label: a for a in agents}
    assert [s.name for s in by["v0 λ_r=0.9"].seeds] == ["seed0", "seed1", "seed2", "seed10"]
    assert [s.name for s in by["v0 λ_r=0.5"].seeds] == ["seed0", "seed1", "seed2"]
    assert by["v1 λ_r=0.5"].version == "v1" and not by["v1 λ_r=0.5"].conditioned
    assert by["v1 λ_r=0.3"].folder == tmp_path / "experimental" / "lambda0.3"
    cond = by["v1 conditioned"]
    assert cond.conditioned and cond.lambda_r == 0.5  # its env config's lambda_r
    assert "lambda_r" in cond.policy.meta["obs_names"]
    assert cond.seeds[1].policy.meta["training"]["seed"] == 1


def test_an_agent_family_beside_its_version_is_named_after_it(tmp_path, templates):
    # agents/traffic/lambda0.5 (a v1 policy) beside agents/v1/lambda0.5: the one in v1/ keeps
    # the plain label the README and the tables use, whichever folder sorts first
    _layout(tmp_path, templates, seeds=1)
    _place(templates["v1"], tmp_path / "traffic" / "lambda0.5", lambda_r=0.5)
    _place(templates["v1"], tmp_path / "zzz" / "lambda0.5", lambda_r=0.5)
    labels = [a.label for a in discover_agents(tmp_path) if a.lambda_r == 0.5 and a.version == "v1"]
    assert labels[:3] == ["v1 λ_r=0.5 (traffic)", "v1 λ_r=0.5", "v1 λ_r=0.5 (zzz)"]


# --------------------------------------------------------------------------------------------
# Tables from known numbers
# --------------------------------------------------------------------------------------------


def _m(success, collision, error, clearance=2.0, reason=None, n=10):
    reason = reason or ("success" if success else "time_limit")
    return {"episodes": n, "success_rate": success, "collision_rate": collision,
            "success_ci95": [max(success - 0.1, 0), min(success + 0.1, 1)],
            "collision_ci95": [max(collision - 0.1, 0), min(collision + 0.1, 1)],
            "mean_tracking_error_m": error, "min_clearance_m": clearance,
            "end_reasons": {reason: n}}  # fmt: skip


def _levels(success, collision, error):
    """Per-level metrics; the first level's success is 0.2 lower than the others'."""
    return {s: _m(success - (0.2 if s == "intermediate" else 0.0), collision, error)
            for s in LEVELS}  # fmt: skip


def test_quantitative_table_seed_and_paper_rows():
    seeds = {f"seed{k}": _levels(sr, 0.1, err)
             for k, (sr, err) in enumerate([(0.5, 1.0), (0.7, 2.0), (0.9, 3.0)])}  # fmt: skip
    q = {
        "v0 λ_r=0.5": {"lambda_r": 0.5, "version": "v0", **seeds["seed1"], "seeds": seeds},
        "v1 λ_r=0.5": {"lambda_r": 0.5, "version": "v1", **_levels(0.8, 0.0, 1.5),
                       "seeds": {"seed0": _levels(0.8, 0.0, 1.5)}},  # one seed: no std row
        "autopilot": {"lambda_r": None, "version": "–", **_levels(0.6, 0.4, 0.3)},
    }  # fmt: skip
    success = quantitative_table(q, "success_rate")
    assert success[0] == "| controller | intermediate | proficient | advanced | expert | avg. |"
    i = success.index("| v0 λ_r=0.5 | 50 [40–60] | 70 [60–80] | 70 [60–80] | 70 [60–80] | 65 |")
    # seeds: intermediate 0.3, 0.5, 0.7; the others 0.5, 0.7, 0.9; averages 0.45, 0.65, 0.85
    assert success[i + 1] == ("| v0 λ_r=0.5, mean ± std over 3 seeds | 50 ± 20 | 70 ± 20 | "
                              "70 ± 20 | 70 ± 20 | 65 ± 20 |")  # fmt: skip
    # one seed gives no std row; the autopilot follows
    assert success[i + 2] == ("| v1 λ_r=0.5 | 60 [50–70] | 80 [70–90] | 80 [70–90] | "
                              "80 [70–90] | 75 |")  # fmt: skip
    assert success[i + 3].startswith("| autopilot | 40 [30–50] |")
    # the paper's Table 3 once, at the end, at every published lambda_r, in its order
    assert success[-3:] == ["| paper λ_r=0.9 | 68 | 66 | 62 | 52 | 62 |",
                            "| paper λ_r=0.5 | 100 | 100 | 86 | 59 | 86 |",
                            "| paper λ_r=0.1 | 65 | 68 | 45 | 54 | 58 |"]  # fmt: skip
    assert len(success) == 2 + 4 + 3
    collision = quantitative_table(q, "collision_rate")
    assert ("| v0 λ_r=0.5, mean ± std over 3 seeds | 10 ± 0 | 10 ± 0 | 10 ± 0 | 10 ± 0 | "
            "10 ± 0 |") in collision  # fmt: skip
    assert "| autopilot | " + "40 [30–50] | " * 4 + "40 |" in collision
    error = quantitative_table(q, "mean_tracking_error_m")
    assert ("| v0 λ_r=0.5, mean ± std over 3 seeds | 2.00 ± 1.00 | 2.00 ± 1.00 | 2.00 ± 1.00 | "
            "2.00 ± 1.00 | 2.00 ± 1.00 |") in error  # fmt: skip
    assert "| v1 λ_r=0.5 | 1.50 | 1.50 | 1.50 | 1.50 | 1.50 |" in error
    assert error[-2] == "| paper λ_r=0.5 | 1.97 | 3.76 | 4.44 | 4.33 | 3.62 |"
    for table in (success, collision, error):
        assert not any(r.startswith("| v1 λ_r=0.5, mean ± std") for r in table)
        assert sum(r.startswith("| paper λ_r=0.5 |") for r in table) == 1
    with pytest.raises(KeyError):
        quantitative_table(q, "nonsense")


def _front(lams=(0.1, 0.3, 0.5, 0.7, 0.9)):
    """A conditioned agent's front: success 1 - lambda/2, error 3 - 2 lambda; seed1 +0.1."""
    shipped = {f"{lam:g}": _levels(1.0 - lam / 2 + 0.05, lam / 4, 3 - 2 * lam) for lam in lams}
    seeds = {"seed0": shipped,
             "seed1": {f"{lam:g}": _levels(1.1 - lam / 2 + 0.05, lam / 4, 3.2 - 2 * lam)
                       for lam in lams}}  # fmt: skip
    return {"version": "v1", "lambdas": list(lams), "shipped": shipped, "seeds": seeds}


def test_front_table_and_series(tmp_path):
    lines = front_table("v1 conditioned", _front())
    # lambda 0.5: success 0.8 (first level 0.6), avg 0.75; the seeds' averages 0.75 and 0.85
    row = next(r for r in lines if r.startswith("| 0.5 |"))
    assert row == ("| 0.5 | 60 | 80 | 80 | 80 | 75 | 12 | 2.00 | 80 ± 7 | 12 ± 0 | 2.10 ± 0.14 | "
                   "86 / 11 / 3.62 |")  # fmt: skip
    assert next(r for r in lines if r.startswith("| 0.3 |")).endswith(" – |")  # no paper at 0.3
    seeds = {"seed0": _levels(0.6, 0.2, 2.0), "seed1": _levels(0.8, 0.0, 3.0)}
    r = {"quantitative": {
        **{f"v0 λ_r={lam:g}": {"lambda_r": lam, "version": "v0", "seeds": seeds,
                               **_levels(0.5 + lam / 2, 0.1, 1 + lam)} for lam in (0.5, 0.9, 0.1)},
        "v1 λ_r=0.5": {"lambda_r": 0.5, "version": "v1", **_levels(0.9, 0.0, 1.0)},
        "v1 conditioned": {"lambda_r": 0.5, "version": "v1", "conditioned": True,
                           **_levels(0.8, 0.0, 2.0)},
        "autopilot": {"lambda_r": None, "version": "–", **_levels(0.5, 0.5, 0.25)}},
        "front": {"v1 conditioned": _front()}}  # fmt: skip
    curves, points = front_series(r)
    assert [c["label"] for c in curves] == ["v0 agents", "v1 conditioned"]
    assert [p["label"] for p in points] == ["v1 agent", "paper (original code)",
                                            "autopilot (LOS+PID)"]  # fmt: skip
    v0 = curves[0]
    assert v0["lambda_r"] == [0.1, 0.5, 0.9]
    np.testing.assert_allclose(v0["error"], [1.1, 1.5, 1.9])
    np.testing.assert_allclose(v0["success"], [0.5, 0.7, 0.9])
    np.testing.assert_allclose(v0["success_std"], [np.std([0.55, 0.75], ddof=1)] * 3)
    np.testing.assert_allclose(curves[1]["error"], [2.8, 2.4, 2.0, 1.6, 1.2])
    paper = points[1]
    assert paper["lambda_r"] == [0.1, 0.5, 0.9]
    np.testing.assert_allclose(paper["success"], [0.58, 0.8625, 0.62])
    np.testing.assert_allclose(points[2]["collision"], [0.5])
    from auv3d.analysis.plotting import plot_front

    png = plot_front(curves, tmp_path / "figures" / "front.png", points=points)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_heldout_table():
    h = {"folder": "x", "files": ["a.toml", "b.toml", "c.toml"], "controllers": ["A", "autopilot"],
         "results": {
             "a.toml": {"A": _m(1.0, 0.0, 1.0, n=1), "autopilot": _m(1.0, 0.0, 0.5, n=1)},
             "b.toml": {"A": _m(0.0, 1.0, 1.0, 0.4, "collision", n=1),
                        "autopilot": _m(0.0, 1.0, 0.5, 0.6, "collision", n=1)},
             "c.toml": {"A": _m(0.0, 0.0, 1.0, float("inf"), "time_limit", n=1),
                        "autopilot": _m(1.0, 0.0, 0.5, float("inf"), n=1)}}}  # fmt: skip
    lines = heldout_table(h)
    assert lines[0] == "| scenario | A | autopilot |"
    assert lines[2] == "| a | success, clearance 2.0 m | success, clearance 2.0 m |"
    assert lines[3] == "| b | collision, clearance 0.4 m | collision, clearance 0.6 m |"
    assert lines[4] == "| c | time_limit, clearance – | success, clearance – |"
    assert lines[5] == "| **success rate** | 33 % (1/3) | 67 % (2/3) |"
    assert lines[6] == "| **collision rate** | 33 % (1/3) | 33 % (1/3) |"


# --------------------------------------------------------------------------------------------
# End to end
# --------------------------------------------------------------------------------------------

_STRAIGHT = 'name = "{name}"\nwaypoints = [[0, 0, 0], [30, 0, 0], [60, 0, 0]]\n'
_BLOCKED = _STRAIGHT + "\n[[obstacles]]\ncenter = [35, 0, 0]\nradius = 5\n"


def test_reproduce_end_to_end(tmp_path, templates):
    agents = _layout(tmp_path / "agents", templates, seeds=2)
    heldout = tmp_path / "heldout"
    heldout.mkdir()
    (heldout / "open.toml").write_text(_STRAIGHT.format(name="open"))
    (heldout / "blocked.toml").write_text(_BLOCKED.format(name="blocked"))
    out = tmp_path / "report"
    assert main(["reproduce", "--agents", str(agents), "--out", str(out), "--episodes", "2",
                 "--heldout", str(heldout), "--no-progress"]) == 0  # fmt: skip
    report = (out / "report.md").read_text()
    # The headline first; the paper's Table 3 once per metric table (and in the headline)
    assert report.index("## Headline") < report.index("## Agents") < report.index("## Quant")
    headline = report.split("## Headline")[1].split("## Agents")[0]
    assert headline.count("| paper λ_r=") == 3 and "| autopilot | 0 / 0 / 0 / 0 |" in headline
    assert (out / "summary.md").read_text().strip() in headline
    assert report.count("| paper λ_r=0.5 | 100 | 100 | 86 | 59 | 86 |") == 1
    assert report.count("| paper λ_r=0.5 | ") == 1 + 3  # the headline, the three metrics
    assert "0.45 | 0.52 | 15 %" in report
    assert "model §10.8" in report and "evaluated in the original code" in report
    # Agents table: folder, version, lambda, seeds, budget and wall time
    assert (f"| v0 λ_r=0.9 | `{agents / 'v0' / 'lambda0.9'}` | v0 | 0.9 | 2 (seed0, seed1) | "
            "1,000 | 1,000, 1,001 | 10 s | 21 s |") in report  # fmt: skip
    assert "| v1 conditioned | " in report and "conditioned (single-λ tests at 0.5)" in report
    metrics = json.loads((out / "metrics.json").read_text())
    q = metrics["quantitative"]
    assert list(q) == ["v0 λ_r=0.9", "v0 λ_r=0.5", "v0 λ_r=0.1", "v1 λ_r=0.5", "v1 conditioned",
                       "autopilot"]  # fmt: skip
    for label in q:
        for level in LEVELS:
            assert q[label][level]["episodes"] == 2
    assert set(q["v0 λ_r=0.5"]["seeds"]) == {"seed0", "seed1"}
    # seeds are copies of one network here: the std over them is 0
    error = report.split("### Mean tracking error [m]")[1].split("###")[0]
    row = next(r for r in error.splitlines()
               if r.startswith("| v0 λ_r=0.5, mean ± std over 2 seeds |"))  # fmt: skip
    assert row.count("± 0.00") == 5
    assert "| v0 λ_r=0.5, mean ± std over 2 seeds | " in report.split("## Pure path")[1]
    # The conditioned agent's front at five lambdas, evaluated with lambda_r fixed
    front = metrics["front"]["v1 conditioned"]
    assert front["lambdas"] == [0.1, 0.3, 0.5, 0.7, 0.9]
    assert set(front["shipped"]["0.3"]) == set(LEVELS) and set(front["seeds"]) == {"seed0", "seed1"}
    assert "### λ-conditioned agent: v1 conditioned" in report
    assert set(metrics["trends"]) == {"success", "collision", "error"}
    for name in ("test_path_3d", "deadend_3d", "horizontal_3d", "vertical_3d", "sonar_deadend",
                 "sector_weights", "lambda_fits", "test_path_compare", "front"):  # fmt: skip
        png = out / "figures" / f"{name}.png"
        assert png.stat().st_size > 10_000, name
    assert len(list((out / "rollouts").glob("*.npz"))) == 6 * 5
    assert (out / "rollouts" / "deadend_v1_conditioned.npz").exists()
    # Held-out: the obstacle-blind autopilot flies the open path and hits the blocked one
    h = metrics["heldout"]
    assert h["files"] == ["blocked.toml", "open.toml"]
    assert h["results"]["open.toml"]["autopilot"]["end_reasons"] == {"success": 1}
    assert h["results"]["blocked.toml"]["autopilot"]["end_reasons"] == {"collision": 1}
    lines = report.split("## Held-out scenarios")[1].splitlines()
    assert next(r for r in lines if r.startswith("| **success rate** |")).endswith("| 50 % (1/2) |")
    assert next(r for r in lines if r.startswith("| open |")).endswith("| success, clearance – |")
    # Robustness: the autopilot and every fixed-lambda agent at 0.5, expert, four settings
    rb = metrics["robustness"]
    assert rb["settings"] == ["0", "1", "2", "stress30"] and rb["scenario"] == "expert"
    # ... and the v1 one (it observes the distance to the end) with terminal guidance
    assert list(rb["results"]) == ["v0 λ_r=0.5", "v1 λ_r=0.5", "autopilot",
                                   "v1 λ_r=0.5 + terminal"]  # fmt: skip
    # Seabed and traffic: the v1 agent at 0.5 alone and with terminal guidance, the autopilot
    sb = metrics["seabed"]
    assert list(sb["results"]) == ["v1 λ_r=0.5", "v1 λ_r=0.5 + terminal", "autopilot"]
    for res in sb["results"].values():
        assert res["terrain"]["episodes"] == 2 and res["canyon"]["episodes"] == 1
        assert res["traffic_encounters"]["episodes"] == 2  # the drawn encounters, a level
        assert res["terrain"]["mean_altitude_error_m"] >= 0  # the seabed is followed
        assert "mean_altitude_error_m" not in res["traffic"]
    seabed = report.split("## Seabed and traffic")[1].split("\n## ")[0]
    row = next(r for r in seabed.splitlines() if r.startswith("| autopilot |"))
    t = sb["results"]["autopilot"]["terrain"]
    rates = f"{100 * t['success_rate']:.0f} / {100 * t['collision_rate']:.0f}"
    assert row.split(" | ")[1] == (f"{rates} ({t['mean_altitude_error_m']:.1f} / "
                                   f"{t['max_altitude_error_m']:.1f} m)")  # fmt: skip
    assert all(len(ms) == 4 and ms[0]["episodes"] == 2 for ms in rb["results"].values())
    # setting 0 is the exact env: the same numbers as the quantitative table's expert column
    exact = rb["results"]["v0 λ_r=0.5"][0]
    assert exact["success_rate"] == q["v0 λ_r=0.5"]["expert"]["success_rate"]
    assert (
        exact["navigation_bound"] == exact["reachable_bound"] == 1.0
        and exact["estimate_success_rate"] == exact["success_rate"]
    )  # exact sensing: the estimate is the truth
    assert rb["results"]["autopilot"][1]["noise"] == 1.0
    for ms in rb["results"].values():
        assert all(0.0 <= m["reachable_bound"] <= m["navigation_bound"] <= 1.0 for m in ms)
    section = report.split("## Robustness to sensing and navigation errors")[1]
    assert "| controller | setting 0 | setting 1 | setting 2 | setting stress30 |" in section
    assert (out / "figures" / "robustness.png").stat().st_size > 10_000
    page = (out / "report.html").read_text()
    # headline, agents, 3 metrics, front, path following, qualitative, dead-end escape,
    # robustness, seabed and traffic, held-out
    assert page.count("<table>") == 12
    assert "<td>paper λ_r=0.5</td>\n<td>100</td>\n<td>100</td>" in page
    # self-contained: every figure embedded (base64), none linked; each with its caption
    import base64

    png = (out / "figures" / "front.png").read_bytes()
    assert f'<img alt="front" src="data:image/png;base64,{base64.b64encode(png).decode()}">' in page
    body = page.split("<body>", 1)[1]  # (the head holds plotly.js, which has an image of its own)
    assert 'src="figures/' not in page and body.count('src="data:image/png;base64,') == 13
    assert page.count("<figcaption>") == 13
    assert report.count("![") == 13
    # the dead end as an escape rate (studies/escape.py): every controller, every v1 agent
    # under the replanner (the hybrid), and the replanner
    de = metrics["deadend_escape"]
    agents = [k for k in q if k != "autopilot"]
    hybrids = [f"{k} + replanner" for k in agents if q[k]["version"] == "v1"]
    assert hybrids == ["v1 λ_r=0.5 + replanner", "v1 conditioned + replanner"]
    assert list(de["results"]) == [*agents, *hybrids, "autopilot", "replanner"]
    assert de["results"]["autopilot"]["end_reasons"] == {"collision": 2}
    assert de["results"]["replanner"]["escaped"] == 2
    section = report.split("## Dead end: escape rate")[1]
    assert "| autopilot | 0 [0, 66] | 100 | – | – | collision 2 |" in section
    assert (out / "figures" / "deadend_escapes.png").stat().st_size > 10_000
    assert "| 0 % [0, 66] escaped |" in (out / "summary.md").read_text()
    # one interactive viewer per qualitative test, plotly.js inlined once, nothing remote
    for sc in ("horizontal", "vertical", "deadend"):
        assert f"<!-- viewer:{sc} -->" in report and f'id="viewer-{sc}"' in page
        assert (out / "viewers" / f"{sc}.html").stat().st_size > 3_000_000
    assert "<!-- viewer:" not in page and not re.search(r"<script[^>]*\bsrc=", page)
    # the time series shows a controller that reached the end, and says which
    shown = report.split("*test_path_current, ")[1].split(" (the agent")[0]
    assert metrics["path_following"][shown]["test_path_current"]["success_rate"] == 1.0 or (
        not any(v["test_path_current"]["success_rate"] for k, v in
                metrics["path_following"].items() if k != "autopilot"))  # fmt: skip
    # the fits interpolate three points, said in the report and the figure; the sensitivity
    # is defined and the paper's inconsistent 81 % is pointed out
    assert metrics["trends"]["error"]["interpolates"] and metrics["trends"]["error"]["points"] == 3
    assert "each curve passes through the points exactly" in report
    assert "**Disturbance sensitivity** = (perturbed − ideal) / ideal" in report
    assert "for λ_r = 0.5 it prints 81 %, but its own 0.54 m and 0.81 m give" in report


def test_worker_processes_change_no_result(tmp_path, templates):
    """The report's evaluations (levels, path tests, the noise study with terminal guidance) in
    two worker processes (common.parallel) give the results of one process, value for value:
    every evaluation seeds its own episodes."""
    from auv3d.studies.reproduce.agents import discover_agents
    from auv3d.studies.reproduce.evaluations import evaluate_all

    root = tmp_path / "agents"
    for kind in ("v0", "v1"):
        for folder in (root / kind / "lambda0.5", root / kind / "lambda0.5/seeds/seed0"):
            _place(templates[kind], folder, lambda_r=0.5, seed=0, total_steps=1000)
    agents = discover_agents(root)
    runs = []
    for workers in (1, 2):
        results, _ = evaluate_all(agents, 2, 1000, [], None, False, tmp_path / f"ro{workers}",
                                  workers)  # fmt: skip
        runs.append(json.dumps(results, sort_keys=True, default=float))
    assert runs[0] == runs[1]
    assert "v1 λ_r=0.5 + terminal" in json.loads(runs[0])["robustness"]["results"]


@pytest.mark.slow  # trains every seed of a tiny study: ~17 s (make test-slow)
def test_reproduce_retrains_every_seed(tmp_path):
    """--train on a tiny budget: one v0 agent of two really trained seeds, retrained."""
    from auv3d.training.train import resolve_config, train

    overrides = ["num_envs=4", "ppo.n_steps=64", "ppo.batch_size=64", "ppo.n_epochs=1",
                 "ppo.net_arch=[8]", "env.episode.max_steps=60", "curriculum.steps=[1, 1]",
                 'curriculum.stages=["beginner", "intermediate"]']  # fmt: skip
    agent = tmp_path / "agents" / "v0" / "lambda0.5"
    for k in range(2):
        cfg = resolve_config("default", None, overrides, lambda_r=0.5, seed=k, total_steps=1024,
                             threads=1)  # fmt: skip
        run = tmp_path / "runs" / f"seed{k}"
        train(cfg, run, echo=lambda *_: None, progress=False)
        dst = agent / "seeds" / f"seed{k}"
        shutil.copytree(run / "policy", dst)
        shutil.copy(run / "config.toml", dst / "train_config.toml")
    for f in ("policy.json", "policy.npz", "train_config.toml"):  # seed1 is the shipped one
        shutil.copy(agent / "seeds" / "seed1" / f, agent / f)
    msgs: list[str] = []
    out = tmp_path / "report"
    r = reproduce(tmp_path / "agents", out, episodes=2, echo=msgs.append, progress=False,
                  heldout=None, train=True, train_steps=4096)  # fmt: skip
    for k in range(2):
        run = out / "retrained" / "v0" / "lambda0.5" / f"seed{k}"
        assert (run / "policy" / "policy.npz").is_file()
        assert json.loads((run / "state.json").read_text())["finished"]
    runs = r["retrain"]["runs"]
    assert [x["seed"] for x in runs] == ["seed0", "seed1"]
    assert all(x["total_steps"] >= 4096 for x in runs)  # the new budget, not the stored 1024
    assert r["agents"][0]["training_seed"] == 1  # the shipped agent: seed1's retrained run
    report = (out / "report.md").read_text()
    assert "## Retraining" in report and "(4,096 steps each)" in report
    assert f"training wall time {r['retrain']['wall_time_s']:.0f} s in all" in report
    assert f"| v0 λ_r=0.5 | seed1 | {runs[1]['total_steps']:,} | " in report
    assert "| v0 λ_r=0.5, mean ± std over 2 seeds | " in report
    assert any("retraining v0 λ_r=0.5 seed0" in m for m in msgs)
    assert "## Held-out scenarios" not in report


def test_paper_table_is_the_published_one():
    assert PAPER["quantitative"][0.9]["collision"] == (16, 28, 34, 38)
    assert PAPER["quantitative"][0.1]["error"] == (3.98, 6.15, 7.91, 7.33)


def test_summary_table_and_readme_update(tmp_path):
    from auv3d.studies.reproduce import README_END, README_START, summary_table, update_readme

    def level(s, c, e):
        return {"success_rate": s, "collision_rate": c, "mean_tracking_error_m": e}

    levels = ("intermediate", "proficient", "advanced", "expert")
    q = {sc: level(0.9, 0.1, 2.0) for sc in levels}
    q["seeds"] = {"seed0": {sc: level(0.8, 0.0, 1.0) for sc in levels},
                  "seed1": {sc: level(0.6, 0.2, 3.0) for sc in levels}}  # fmt: skip
    one = {"mean_tracking_error_m": 0.25, "end_reasons": {"success": 1}}
    r = {
        "quantitative": {"v1 λ_r=0.5": q},
        "path_following": {"v1 λ_r=0.5": {"test_path": one, "test_path_current": one}},
        "qualitative": {"v1 λ_r=0.5": {"deadend": {"end_reasons": {"collision": 1}}}},
    }
    table = summary_table(r)
    row = next(ln for ln in table.splitlines() if ln.startswith("| v1"))
    assert "90 / 90 / 90 / 90 (avg 70 ± 14 over 2 seeds)" in row
    assert "| 10 (10 ± 14) | 2.00 (2.00 ± 1.41) | 0.25 / 0.25 | collision |" in row
    assert "| paper λ_r=0.5 | 100 / 100 / 86 / 59 | 11 | 3.62 | 0.54 / 0.81 | escaped |" in table
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{README_START}\nold\n{README_END}\nrest\n")
    update_readme(readme, table)
    text = readme.read_text()
    assert "old" not in text and row in text and text.startswith("intro\n")
    assert text.endswith(f"{README_END}\nrest\n")
    readme.write_text("no markers")
    with pytest.raises(ValueError, match="no results markers"):
        update_readme(readme, table)


def test_sections_render_in_order_and_drop_when_their_results_are_absent():
    """Every section has its template; a section whose context is None is left out."""
    from auv3d.studies.reproduce.render import SECTIONS, TEMPLATES, Report, render_markdown

    assert [s.name for s in SECTIONS][:2] == ["headline", "agents"]
    for s in SECTIONS:
        assert (TEMPLATES / "sections" / f"{s.name}.md.j2").is_file(), s.name
    tests = ("horizontal", "vertical", "deadend")
    one = {"end_reasons": {"success": 1}, "mean_tracking_error_m": 0.5, "min_clearance_m": 2.0,
           "success_rate": 1.0}  # fmt: skip
    r = {"agents": [], "retrain": None, "heldout": None, "robustness": None, "front": {},
         "trends": None, "wall_time_s": 12.0,
         "quantitative": {"autopilot": {"lambda_r": None, "version": "–",
                                        **_levels(0.5, 0.5, 0.25)}},
         "path_following": {"autopilot": {"lambda_r": None, "test_path": one,
                                          "test_path_current": one}},
         "qualitative": {"autopilot": dict.fromkeys(tests, one)}}  # fmt: skip
    md = render_markdown(r, Report(episodes=10, seed=7))
    heads = [ln for ln in md.splitlines() if ln.startswith("## ")]
    assert heads == ["## Headline", "## Agents", "## Quantitative results",
                     "## Pure path following (test_path)", "## Qualitative tests"]  # fmt: skip
    assert "Generated by `auv3d reproduce` in 12 s" in md and "same 10 episodes" in md
    assert "<!-- viewer:" not in md  # no viewers were made
    assert "\n\n\n" not in md
    md = render_markdown(r, Report(10, 7, viewers=("deadend",)), sections=SECTIONS[5:6])
    assert md.count("<!-- viewer:") == 3 and "## Headline" not in md


def test_heldout_line_and_its_readme_block(tmp_path):
    from auv3d.studies.reproduce.render import (
        HELDOUT_END,
        HELDOUT_START,
        README_END,
        README_START,
        update_readme,
    )
    from auv3d.studies.reproduce.tables import heldout_line

    ok, hit = _m(1.0, 0.0, 1.0, n=1), _m(0.0, 1.0, 1.0, n=1)
    h = {"files": ["a.toml", "b.toml"], "controllers": ["A", "autopilot"],
         "results": {"a.toml": {"A": ok, "autopilot": hit},
                     "b.toml": {"A": ok, "autopilot": ok}}}  # fmt: skip
    line = heldout_line(h)
    assert line == "Held-out scenarios succeeded in, of 2: A 2; autopilot 1.\n"
    readme = tmp_path / "README.md"
    readme.write_text(
        f"{README_START}\nold\n{README_END}\nx\n{HELDOUT_START}\nold\n{HELDOUT_END}\n"
    )
    update_readme(readme, "table\n", line)
    assert readme.read_text() == (f"{README_START}\ntable\n{README_END}\nx\n{HELDOUT_START}\n"
                                  f"{line}{HELDOUT_END}\n")  # fmt: skip
    readme.write_text(f"{README_START}\n{README_END}\n")
    with pytest.raises(ValueError, match="no results markers"):
        update_readme(readme, "table\n", line)
