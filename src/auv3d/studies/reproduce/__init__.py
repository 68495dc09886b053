"""`auv3d reproduce`: the paper's evaluation in one command, into a self-contained report.

    auv3d reproduce [--agents agents/] [--out report/] [--episodes 100] [--seed 1000]
                    [--heldout scenarios/heldout] [--train [--train-steps N]] [--no-viewers]

Agents are found in ``--agents`` laid out as ``<version>/<name>/`` (``v0/lambda0.5/``,
``v1/conditioned/``), each the shipped policy (policy.json + policy.npz + train_config.toml)
with every trained seed below it in ``seeds/<seed>/`` (the shipped one included); the old flat
layout ``<name>/policy.json`` is read as v0 agents without seeds. For every agent and the
LOS+PID autopilot baseline:

* the headline table (summary.md, also the README's results block);
* the quantitative tables, one per metric: intermediate, proficient, advanced, expert,
  ``episodes`` each (the same seeded episodes for every controller), success/collision rates
  with 95 % Wilson intervals and the mean tracking error of the shipped agent, the mean ± std
  over its seeds, and the paper's Table 3 once at the end;
* success, collision and error against lambda_r with the paper's fits (quadratic, exponential)
  for the v0 agents, and the trade-off front (success and collision against tracking error) of
  every controller family, the paper's agents and the autopilot (figures/front.png);
* a lambda-conditioned agent (one that observes lambda_r) at lambda_r = 0.1, 0.3, ..., 0.9;
* pure path following on test_path without and with current (ideal, perturbed, disturbance
  sensitivity, with the mean ± std over seeds), beside the paper's Table 4;
* the qualitative tests (horizontal, vertical, dead end) as 3D figures and interactive 3D
  viewers (`auv3d.analysis.viewer`), time series, the sonar image of the dead end and the
  sector weighting beta_oa;
* the robustness to sensor noise and every scenario file in ``--heldout`` (if that folder
  exists), one episode per controller.

With ``--train``, every seed is first retrained from its train_config.toml (optionally with
``--train-steps`` steps) into ``--out``/retrained/, and the retrained policies are evaluated.

Everything is written to ``--out``: report.md, report.html (figures and viewers embedded,
plotly.js inlined: it opens offline), summary.md, metrics.json, figures/*.png,
viewers/*.html, rollouts/*.npz.

The package, by what each module does:

* `paper`: the study's fixed sets (levels, tests, lambda_r values, noise levels) and the
  paper's published numbers;
* `agents`: finding the agents and their seeds, retraining them;
* `evaluations`: the evaluations, each distinct one run once, into the results dict
  (metrics.json) and the recorded rollouts;
* `tables`: Markdown tables from the results dict alone;
* `figures`: the fits, the front and every figure, from the results and the rollouts;
* `render`: the sections (Jinja2 templates in ``templates/``), Markdown to HTML
  (markdown-it-py), the README's results block;
* `study`: `reproduce` and `write_report`, which run the above in order.

Adding a section (say, the dead-end escape rate) is two small changes:

1. In `evaluations.evaluate_all`, add the evaluations it needs (``ev.add(...)`` before
   ``ev.run``) and store their numbers under a new key of the results dict
   (``results["escape"] = {...}``): metrics.json then carries them.
2. In `render`, write a context function ``_escape(results, report) -> dict | None`` (None
   when the results lack the key, so that older metrics.json files still render) that
   returns the template's variables, typically a table from a function in `tables`, and add
   ``Section("escape", _escape)`` to `render.SECTIONS` where it should appear; then write
   ``templates/sections/escape.md.j2``: a ``## Heading``, the prose, ``{{ table }}`` and
   ``{{ figure("name", "alt", "caption") }}`` for a figure drawn in `figures.draw_figures`.

The HTML page, the headline and the README block need no change.
"""

from auv3d.studies.reproduce.agents import (
    Agent,
    SeedPolicy,
    discover_agents,
    is_conditioned,
    retrain_agents,
)
from auv3d.studies.reproduce.figures import fit_trends, front_series
from auv3d.studies.reproduce.paper import PAPER
from auv3d.studies.reproduce.render import (
    README_END,
    README_START,
    SECTIONS,
    Section,
    markdown_to_html,
    update_readme,
)
from auv3d.studies.reproduce.study import reproduce, write_report
from auv3d.studies.reproduce.tables import (
    front_table,
    heldout_table,
    path_following_table,
    quantitative_table,
    robustness_table,
    summary_table,
)

__all__ = [
    "PAPER",
    "README_END",
    "README_START",
    "SECTIONS",
    "Agent",
    "SeedPolicy",
    "Section",
    "discover_agents",
    "fit_trends",
    "front_series",
    "front_table",
    "heldout_table",
    "is_conditioned",
    "markdown_to_html",
    "path_following_table",
    "quantitative_table",
    "reproduce",
    "retrain_agents",
    "robustness_table",
    "summary_table",
    "update_readme",
    "write_report",
]
