"""studies/escape.py: the dead-end escape rate, its interval and its report lines."""

from __future__ import annotations

import numpy as np

from auv3d.analysis.evaluate import load_controller
from auv3d.studies.escape import escape_cell, escape_metrics, escape_section, escape_study


def test_escape_metrics_of_the_baselines():
    """The replanner escapes every one of 3 episodes, with a plausible time and path (the
    straight path is 100 m; around the shell is longer); the autopilot escapes none."""
    rp, ros = escape_metrics(load_controller("replanner"), 3, 5000)
    assert rp["escaped"] == 3 and rp["escape_rate"] == 1.0
    lo, hi = rp["escape_ci95"]
    assert 0.4 < lo < 0.5 and hi == 1.0  # Wilson, 3 of 3
    assert 150.0 < rp["path_length_m"]["mean"] < 400.0
    assert 80.0 < rp["time_to_goal_s"]["mean"] < 300.0
    assert len(ros) == 3 and all(ro.meta["scene"] == "deadend_random" for ro in ros)
    ap, _ = escape_metrics(load_controller("autopilot"), 3, 5000)
    assert ap["escaped"] == 0 and ap["path_length_m"]["mean"] is None
    assert ap["end_reasons"] == {"collision": 3}


def test_escape_study_writes_rollouts_figure_and_lines(tmp_path):
    r = escape_study([("autopilot", load_controller("autopilot"), None)], 2, 1000, tmp_path)
    assert (tmp_path / "figures" / "deadend_escapes.png").stat().st_size > 10_000
    assert len(list((tmp_path / "rollouts" / "deadend_random").glob("*.npz"))) == 2
    res = {"deadend_escape": r}
    assert escape_cell(res, "autopilot") == "0 % [0, 66] escaped"
    assert escape_cell(res, "nobody") is None
    lines = escape_section(res)
    row = next(ln for ln in lines if ln.startswith("| autopilot |"))
    assert row == "| autopilot | 0 [0, 66] | 100 | – | – | collision 2 |"
    assert escape_section({}) == []
    assert np.isclose(r["results"]["autopilot"]["collision_rate"], 1.0)
