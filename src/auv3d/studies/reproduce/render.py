"""The report as Markdown and HTML: its sections, each a context function and a Jinja2
template, rendered in order; Markdown to HTML with markdown-it-py; figures embedded; the
README's results block.

A section is a `Section`: a name, which is also its template
(``templates/sections/<name>.md.j2``), and a function from the results dict (metrics.json)
and the `Report` (episodes, seed, viewers) to the template's variables, or None to leave the
section out (a study that was not run). `SECTIONS` holds them in the order they appear; the
template calls ``figure(name, alt, caption)`` for a figure of ``figures/``.
"""

from __future__ import annotations

import base64
import html
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from auv3d.studies.reproduce import tables as tb
from auv3d.studies.reproduce.paper import METRICS, QUALITATIVE

__all__ = [
    "HELDOUT_END",
    "HELDOUT_START",
    "README_END",
    "README_START",
    "SECTIONS",
    "Report",
    "Section",
    "markdown_to_html",
    "render_markdown",
    "update_readme",
]

TEMPLATES = Path(__file__).with_name("templates")


@dataclass(frozen=True)
class Report:
    """What a section needs beside the results: the episodes and seed of the evaluation, the
    scenes with an interactive viewer, the controller of the time-series figure."""

    episodes: int
    seed: int
    viewers: tuple[str, ...] = ()
    timeseries: str | None = None


@dataclass(frozen=True)
class Section:
    """One section of the report: `context(results, report)` gives the variables of its
    template ``templates/sections/<name>.md.j2``, or None to leave it out."""

    name: str
    context: Callable[[dict, Report], dict | None] = field(repr=False)


def _md(lines: list[str]) -> str:
    return "\n".join(lines)


def _headline(r: dict, rep: Report) -> dict:
    return {"table": tb.summary_table(r).rstrip("\n")}


def _agents(r: dict, rep: Report) -> dict:
    return {"table": _md(tb.agents_table(r["agents"]))}


def _retraining(r: dict, rep: Report) -> dict | None:
    rt = r.get("retrain")
    if not rt:
        return None
    steps = f"{rt['train_steps']:,} steps each" if rt["train_steps"] else "their stored budgets"
    return {"steps": steps, "runs": len(rt["runs"]), "wall_time_s": rt["wall_time_s"],
            "table": _md(tb.retrain_table(rt))}  # fmt: skip


def _quantitative(r: dict, rep: Report) -> dict:
    names = {"success_rate": "Success rate [%]", "collision_rate": "Collision rate [%]",
             "mean_tracking_error_m": "Mean tracking error [m]"}  # fmt: skip
    out: dict = {"tables": [(names[key], _md(tb.quantitative_table(r["quantitative"], key)))
                            for key, _ in METRICS], "trends": None}  # fmt: skip
    trends = r.get("trends")
    if trends:
        lines = []
        for name, t in trends.items():
            if t["params"] is None:
                params = "fit failed: " + t.get("error", "")
            else:
                params = ", ".join(
                    f"{k} = {v:.4g}" for k, v in zip("abc", t["params"], strict=True)
                )
            unit = "m" if name == "error" else "rate as a fraction"
            lines.append(f"{name} ({unit}): y = {t['model']}; {params}")
        points = next(iter(trends.values())).get("points")
        out.update(trends=lines, points=points, interpolates=points is not None and points <= 3)
    out["fronts"] = [(label, _md(tb.front_table(label, fr)))
                     for label, fr in (r.get("front") or {}).items()]  # fmt: skip
    return out


def _path_following(r: dict, rep: Report) -> dict:
    return {"table": _md(tb.path_following_table(r["path_following"])),
            "timeseries": rep.timeseries}  # fmt: skip


def _qualitative(r: dict, rep: Report) -> dict:
    lines = ["| controller | " + " | ".join(QUALITATIVE) + " |",
             "|---|" + "---|" * len(QUALITATIVE)]  # fmt: skip
    for label, res in r["qualitative"].items():
        cells = []
        for s in QUALITATIVE:
            m = res[s]
            end = ", ".join(m["end_reasons"])
            cells.append(f"{end}; clearance {m['min_clearance_m']:.1f} m, "
                         f"error {m['mean_tracking_error_m']:.1f} m")  # fmt: skip
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return {"table": _md(lines), "scenarios": QUALITATIVE, "viewers": bool(rep.viewers),
            "sonar_label": next(iter(r["qualitative"]), "first controller")}  # fmt: skip


def _escape(r: dict, rep: Report) -> dict | None:
    from auv3d.studies.escape import escape_section

    lines = escape_section(r)
    return {"body": _md(lines[2:]).strip()} if lines else None  # (the heading is the template's)


def _robustness(r: dict, rep: Report) -> dict | None:
    rb = r.get("robustness")
    if not rb or not rb["results"]:
        return None
    return {"scenario": rb["scenario"], "episodes": rep.episodes, "seed": rep.seed,
            "table": _md(tb.robustness_table(rb))}  # fmt: skip


def _seabed(r: dict, rep: Report) -> dict | None:
    sb = r.get("seabed")
    if not sb or not sb["results"]:
        return None
    return {"episodes": rep.episodes, "seed": rep.seed, "table": _md(tb.seabed_table(sb))}


def _heldout(r: dict, rep: Report) -> dict | None:
    h = r.get("heldout")
    if not h:
        return None
    return {"folder": h["folder"], "seed": rep.seed, "table": _md(tb.heldout_table(h))}


SECTIONS: list[Section] = [
    Section("headline", _headline),
    Section("agents", _agents),
    Section("retraining", _retraining),
    Section("quantitative", _quantitative),
    Section("path_following", _path_following),
    Section("qualitative", _qualitative),
    Section("escape", _escape),
    Section("robustness", _robustness),
    Section("seabed", _seabed),
    Section("heldout", _heldout),
]


def _figure(name: str, alt: str, caption: str) -> str:
    """A figure of figures/: the image, then its caption as an italic line."""
    return f"![{alt}](figures/{name}.png)\n*{caption}*"


def _environment():
    import jinja2

    env = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), autoescape=False,
                             trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
                             undefined=jinja2.StrictUndefined)  # fmt: skip
    env.globals["figure"] = _figure
    return env


def render_markdown(results: dict, report: Report, sections: list[Section] | None = None) -> str:
    """report.md from the results dict: the introduction, then every section whose context
    is not None, in the order of `sections` (default `SECTIONS`)."""
    env = _environment()
    texts = []
    for section in SECTIONS if sections is None else sections:
        ctx = section.context(results, report)
        if ctx is not None:
            texts.append(env.get_template(f"sections/{section.name}.md.j2").render(**ctx).strip())
    wall = results.get("wall_time_s", math.nan)
    md = env.get_template("report.md.j2").render(
        sections="\n\n".join(texts), episodes=report.episodes, seed=report.seed,
        wall_time_s=wall if math.isfinite(wall) else 0,
    )  # fmt: skip
    return re.sub(r"\n{3,}", "\n\n", md).strip() + "\n"


_FIGURE = re.compile(r'<p><img src="([^"]+)" alt="([^"]*)" ?/?>\s*<em>(.*?)</em></p>', re.S)
_VIEWER = re.compile(r"<!-- viewer:([A-Za-z0-9_.-]+) -->")


def markdown_to_html(md: str, title: str, base: str | Path | None = None,
                     viewers: dict[str, str] | None = None) -> str:  # fmt: skip
    """report.md as one HTML page (markdown-it-py, CommonMark with tables): an image followed
    by an italic line becomes a figure with its caption; with `base` (the report folder) the
    figures are embedded as base64 data URIs, so that the page is self-contained; `viewers`
    (scene -> HTML fragment of `analysis.viewer.viewer_div`) replace their
    ``<!-- viewer:scene -->`` markers, with plotly.js inlined once in the head."""
    from markdown_it import MarkdownIt

    body = MarkdownIt("commonmark", {"html": True}).enable("table").render(md)
    body = _FIGURE.sub(r'<figure><img alt="\2" src="\1"><figcaption>\3</figcaption></figure>', body)
    viewers = viewers or {}

    def viewer(match):
        div = viewers.get(match.group(1))
        return f'<div class="viewer">{div}</div>' if div else ""

    if base is not None:  # the body only: plotly.js, in the head, is no figure of ours
        body = _embed(body, Path(base))
    body = _VIEWER.sub(viewer, body)
    plotly_js = ""
    if viewers:
        from auv3d.analysis.viewer import plotly_js as _plotly_js

        plotly_js = _plotly_js()
    page = (
        _environment()
        .get_template("report.html.j2")
        .render(title=html.escape(title), body=body, plotly_js=plotly_js)
    )
    return page


def _embed(page: str, base: Path) -> str:
    """Replace every ``src="figures/x.png"`` by the file's bytes as a base64 data URI."""

    def data(match):
        f = base / match.group(1)
        if not f.is_file():
            raise FileNotFoundError(f"report figure not found: {f}")
        return 'src="data:image/png;base64,' + base64.b64encode(f.read_bytes()).decode() + '"'

    return re.sub(r'src="(figures/[^"]+\.png)"', data, page)


# --------------------------------------------------------------------------------------------
# The README's results section, regenerated from the report
# --------------------------------------------------------------------------------------------

README_START = "<!-- results:start (written by `auv3d reproduce --readme README.md`) -->"
README_END = "<!-- results:end -->"


HELDOUT_START = "<!-- heldout:start (written by `auv3d reproduce --readme README.md`) -->"
HELDOUT_END = "<!-- heldout:end -->"


def _replace_block(text: str, start: str, end: str, body: str, name: str) -> str:
    if start not in text or end not in text:
        raise ValueError(f"{name}: no results markers ({start} ... {end})")
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{start}\n{body}{end}{tail}"


def update_readme(readme: str | Path, summary: str, heldout: str | None = None) -> None:
    """Replace the text between the results markers of `readme` by `summary` and, given
    `heldout` (`tables.heldout_line`), the text between its held-out markers."""
    readme = Path(readme)
    text = _replace_block(readme.read_text(), README_START, README_END, summary, str(readme))
    if heldout is not None:
        text = _replace_block(text, HELDOUT_START, HELDOUT_END, heldout, str(readme))
    readme.write_text(text)
