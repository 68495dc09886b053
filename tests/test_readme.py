"""The README quotes only results that its committed sources hold.

* The results block (between the results markers) is `summary_table` of
  ``agents/metrics/report.json``, the metrics.json of `auv3d reproduce --agents agents`
  committed beside the agents: regenerate both together (README, Results).
* In the Results prose (from ``## Results`` to the sensing subsection), every success quad
  ``a / b / c / d``, every seed spread ``m ± s`` (but those the sentence calls validation
  results), every held-out count ``k of n`` and every two-decimal distance ``x.xx m`` must be
  a number of that file (or of the paper's tables, which the report prints beside ours).
* The held-out block (between the held-out markers) is `heldout_line` of the same file.
* The 500-episode table is ``agents/metrics/v1_lambda0.5_500.json``, the metrics.json of the
  `auv3d evaluate` command quoted above it.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from auv3d.studies.reproduce import PAPER, README_END, README_START, summary_table
from auv3d.studies.reproduce.paper import LEVEL_SCENARIOS
from auv3d.studies.reproduce.render import HELDOUT_END, HELDOUT_START
from auv3d.studies.reproduce.tables import heldout_line

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
REPORT = ROOT / "agents" / "metrics" / "report.json"
EVAL_500 = ROOT / "agents" / "metrics" / "v1_lambda0.5_500.json"


@pytest.fixture(scope="module")
def report() -> dict:
    return json.loads(REPORT.read_text())


def _results_prose() -> str:
    section = README.split("\n## Results\n", 1)[1].split("\n### Sensing and navigation", 1)[0]
    for start, end in ((README_START, README_END), (HELDOUT_START, HELDOUT_END)):
        block = section.split(start, 1)[1].split(end, 1)[0]
        section = section.replace(block, "")  # the prose around the generated blocks
    return section


def test_results_block_is_the_committed_reports_summary(report):
    block = README.split(README_START, 1)[1].split(README_END, 1)[0]
    assert block.strip() == summary_table(report).strip(), (
        "README's results block differs from summary_table(agents/metrics/report.json): "
        "regenerate it (auv3d reproduce --agents agents --out report --readme README.md, then "
        "cp report/metrics.json agents/metrics/report.json)"
    )


def test_heldout_block_is_the_committed_reports(report):
    block = README.split(HELDOUT_START, 1)[1].split(HELDOUT_END, 1)[0]
    assert block.strip() == heldout_line(report["heldout"]).strip()


def _pct(x: float) -> int:
    return round(100 * x + 1e-9)  # as the report rounds (f"{100 * x:.0f}", half to even aside)


def _numbers(report: dict) -> dict[str, set]:
    """What the committed report lets the README quote, as the report prints it."""
    q, pf = report["quantitative"], report["path_following"]
    quads, spreads, metres = set(), set(), set()
    for res in q.values():
        quads.add(" / ".join(f"{100 * res[s]['success_rate']:.0f}" for s in LEVEL_SCENARIOS))
        metres.add(f"{np.mean([res[s]['mean_tracking_error_m'] for s in LEVEL_SCENARIOS]):.2f}")
    for fr in (report.get("front") or {}).values():
        for res in fr["shipped"].values():
            quads.add(" / ".join(f"{100 * res[s]['success_rate']:.0f}" for s in LEVEL_SCENARIOS))
    for lam, paper in PAPER["quantitative"].items():
        quads.add(" / ".join(f"{v:.0f}" for v in paper["success"]))
        metres.update(f"{v:.2f}" for v in PAPER["path_following"][lam][:2])
    for res in pf.values():
        for s in ("test_path", "test_path_current"):
            metres.add(f"{res[s]['mean_tracking_error_m']:.2f}")
    summary = summary_table(report)
    spreads.update(re.findall(r"\d+ ± \d+", summary))
    spreads.update(re.findall(r"\d+\.\d+ ± \d+\.\d+", summary))
    h = report["heldout"]
    n = len(h["files"])
    counts = {f"{round(sum(h['results'][f][c]['success_rate'] for f in h['files']))} of {n}"
              for c in h["controllers"]}  # fmt: skip
    return {"quads": quads, "spreads": spreads, "metres": metres, "counts": counts}


def test_results_prose_quotes_only_the_committed_report(report):
    prose = _results_prose()
    allowed = _numbers(report)
    wrong = []
    for m in re.finditer(r"\d+ / \d+ / \d+ / \d+", prose):
        if m.group() not in allowed["quads"]:
            wrong.append(f"success {m.group()}")
    for m in re.finditer(r"\d+(?:\.\d+)? ± \d+(?:\.\d+)?", prose):
        if "validation" in prose[m.end() : m.end() + 30]:
            continue  # a validation result (experiments/log.jsonl), not the report's
        if m.group() not in allowed["spreads"]:
            wrong.append(f"spread {m.group()}")
    for m in re.finditer(r"\b\d+ of \d+\b", prose):
        if m.group() not in allowed["counts"]:
            wrong.append(f"held-out {m.group()}")
    for m in re.finditer(r"\b(\d+\.\d\d)(?: / (\d+\.\d\d))*(?: / (\d+\.\d\d))? m\b", prose):
        for v in re.findall(r"\d+\.\d\d", m.group()):
            if v not in allowed["metres"]:
                wrong.append(f"distance {v} m")
    assert not wrong, (
        "README's Results quote numbers that agents/metrics/report.json does not hold: "
        + ", ".join(wrong)
    )


def test_the_prose_check_can_fail(report):
    allowed = _numbers(report)
    assert "100 / 100 / 100 / 101" not in allowed["quads"]
    assert "12 of 11" not in allowed["counts"] and "0.01" not in allowed["metres"]
    assert len(allowed["quads"]) >= 5 and len(allowed["counts"]) >= 3


def test_500_episode_table_is_the_committed_evaluation():
    metrics = json.loads(EVAL_500.read_text())
    table = README.split("--episodes 500 --seed 1000`):", 1)[1].split("\n\n", 2)[1]
    rows = [r for r in table.splitlines() if r.startswith("| ") and not r.startswith("| level")]
    assert [r.split(" | ")[0][2:] for r in rows] == list(LEVEL_SCENARIOS)
    for row, level in zip(rows, LEVEL_SCENARIOS, strict=True):
        m = metrics[level]
        assert m["episodes"] == 500
        cells = [c.strip() for c in row.strip("|").split("|")]
        for cell, key in zip(cells[1:3], ("success", "collision"), strict=True):
            rate, lo, hi = (float(v) for v in re.findall(r"\d+(?:\.\d+)?", cell))
            assert rate == pytest.approx(100 * m[f"{key}_rate"], abs=0.05), (level, key)
            ci = m[f"{key}_ci95"]
            assert (lo, hi) == (round(100 * ci[0]), round(100 * ci[1])), (level, key)
        assert float(cells[3]) == pytest.approx(m["mean_tracking_error_m"], abs=0.005)
