"""`reproduce`: discover the agents, run every evaluation, draw the figures, write the report;
`write_report`: the figures, viewers and pages from a results dict and its rollouts alone."""

from __future__ import annotations

import json
import time
from pathlib import Path

from auv3d.common.parallel import map_jobs
from auv3d.studies.reproduce.agents import discover_agents, retrain_agents
from auv3d.studies.reproduce.evaluations import evaluate_all
from auv3d.studies.reproduce.figures import draw_figures
from auv3d.studies.reproduce.paper import QUALITATIVE
from auv3d.studies.reproduce.render import Report, markdown_to_html, render_markdown
from auv3d.studies.reproduce.render import update_readme as _update_readme
from auv3d.studies.reproduce.tables import heldout_line, summary_table

__all__ = ["reproduce", "write_report"]

# The report's viewers: slider positions and every third sonar row and column (a page of
# about 3 MB per scene of nine controllers, beside plotly.js's 4.8 MB, inlined once)
VIEWER_FRAMES = 80
VIEWER_RAY_STRIDE = 3


def reproduce(agents_dir: str | Path = "agents", out: str | Path = "report", episodes: int = 100,
              seed: int = 1000, echo=print, progress: bool = True,
              heldout: str | Path | None = Path("scenarios/heldout"), train: bool = False,
              train_steps: int | None = None, readme: str | Path | None = None,
              viewers: bool = True, workers: int | None = None) -> dict:  # fmt: skip
    """Evaluate every agent of `agents_dir` and the autopilot; write the report into `out`.

    `heldout`: a folder of scenario files flown once by every controller (skipped if it does
    not exist or is None). `train`: retrain every seed first (`retrain_agents`, into
    out/retrained, `train_steps` steps each if given) and evaluate the retrained policies.
    `viewers`: embed an interactive 3D viewer of each qualitative test in report.html (and
    write it alone into out/viewers/). `workers`: processes the evaluations run in (default:
    numba's thread count, which the CLI's ``--threads`` sets; the results do not depend on
    it, `common.parallel`)."""
    import numba

    workers = numba.get_num_threads() if workers is None else workers
    t0 = time.perf_counter()
    out = Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    agents = discover_agents(agents_dir)
    retrain = None
    if train:
        agents, retrain = retrain_agents(agents, out / "retrained", train_steps, echo, progress)
    heldout_files = []
    if heldout is not None and Path(heldout).is_dir():
        heldout_files = sorted(Path(heldout).glob("*.toml"))
    results, rollouts = evaluate_all(agents, episodes, seed, heldout_files, heldout, progress,
                                     out / "rollouts", workers)  # fmt: skip
    results["retrain"] = retrain
    results["deadend_escape"] = _escape_study(agents, episodes, seed, out, workers)
    write_report(results, rollouts, out, episodes, seed, t0=t0, readme=readme, viewers=viewers,
                 workers=workers)  # fmt: skip
    echo(f"wrote {out}/report.md, report.html, summary.md, metrics.json, figures/, viewers/ and "
         f"rollouts/ in {results['wall_time_s']:.0f} s")  # fmt: skip
    return results


def _escape_study(agents, episodes: int, seed: int, out: Path, workers: int) -> dict:
    """The dead end as an escape rate: every agent, every v1 agent under the replanner (the
    hybrid), the autopilot and the replanner through deadend_random (`auv3d.studies.escape`,
    a section of its own)."""
    from auv3d.analysis.evaluate import AutopilotPolicy
    from auv3d.analysis.replanning import ReplannerPolicy, hybrid_name
    from auv3d.studies.escape import escape_study
    from auv3d.studies.reproduce.evaluations import _config_at

    def config(a):
        return _config_at(a.policy, a.lambda_r if a.conditioned else None)

    flyers = [(a.label, a.policy, config(a)) for a in agents]
    flyers += [(hybrid_name(a.label), ReplannerPolicy(follower=a.policy), config(a))
               for a in agents if a.version == "v1"]  # fmt: skip
    flyers += [("autopilot", AutopilotPolicy(), None), ("replanner", ReplannerPolicy(), None)]
    return escape_study(flyers, episodes, seed, out, workers)


def write_report(results: dict, rollouts: dict, out: str | Path, episodes: int, seed: int,
                 t0: float | None = None, readme: str | Path | None = None,
                 viewers: bool = True, workers: int = 1) -> dict:  # fmt: skip
    """Figures, viewers, metrics.json, report.md, summary.md and report.html into `out`, from
    the results dict and the rollouts per test scenario (`evaluate_all`'s). Fills the
    results' ``trends`` and (with `t0`, a `time.perf_counter` reading) ``wall_time_s``. The
    figures and the viewers are drawn side by side with `workers` > 1."""
    out = Path(out)
    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)

    def draw(job: str):
        if job == "figures":
            return draw_figures(results, rollouts, figs)
        from auv3d.analysis.viewer import view_figure, viewer_div, write_viewer

        divs: dict[str, str] = {}
        for sc in QUALITATIVE:
            if rollouts.get(sc):
                fig = view_figure(rollouts[sc], sc, VIEWER_FRAMES, VIEWER_RAY_STRIDE)
                write_viewer(None, out / "viewers" / f"{sc}.html", figure=fig)
                divs[sc] = viewer_div(div_id=f"viewer-{sc}", figure=fig)
        return divs

    drawn, *rest = map_jobs(draw, ["figures", *(["viewers"] if viewers else [])], workers)
    divs = rest[0] if rest else {}
    results["trends"] = drawn["trends"]
    if t0 is not None:
        results["wall_time_s"] = time.perf_counter() - t0
    (out / "metrics.json").write_text(json.dumps(results, indent=2, default=float) + "\n")
    report = Report(episodes, seed, tuple(divs), drawn["timeseries"])
    md = render_markdown(results, report)
    (out / "report.md").write_text(md)
    (out / "summary.md").write_text(summary_table(results))
    page = markdown_to_html(md, "auv3d reproduction report", base=out, viewers=divs)
    (out / "report.html").write_text(page)
    if readme is not None:
        _update_readme(readme, summary_table(results), heldout_line(results.get("heldout")))
    return results
