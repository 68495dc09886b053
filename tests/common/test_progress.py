"""Progress off a terminal: lines with steps, rate and ETA, at most LOG_INTERVAL_S apart."""

from __future__ import annotations

import io
import re
import subprocess
import sys
import time

import pytest

from auv3d.common import progress


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


LINE = re.compile(r"^stage 1/5 beginner: (\d+)/1000 step \(\d+%\), .+/s, ETA \S+(, fps=3)?$")


def test_off_a_terminal_lines_come_while_the_work_is_silent(monkeypatch):
    monkeypatch.setattr(progress, "LOG_INTERVAL_S", 0.3)
    buf = io.StringIO()
    bar = progress.progress_bar(total=1000, desc="stage 1/5 beginner", unit="step", stream=buf)
    for _ in range(5):  # updates far more often than the interval: rate-limited
        bar.update(100)
        bar.set_postfix({"fps": 3}, refresh=False)
        bar.refresh()
    time.sleep(1.0)  # no update for three intervals: the heartbeat writes
    bar.close()
    lines = buf.getvalue().splitlines()
    assert "\r" not in buf.getvalue()
    assert all(LINE.match(line) for line in lines), lines
    assert lines[0].startswith("stage 1/5 beginner: 0/1000")  # at the start
    assert lines[-1].startswith("stage 1/5 beginner: 500/1000")  # and as it ended
    assert 4 <= len(lines) <= 7  # start, ~3 heartbeats, close; not one per update


def test_on_a_terminal_a_bar_and_disabled_nothing():
    tty = _Tty()
    bar = progress.progress_bar(total=10, desc="x", stream=tty)
    bar.update(10)
    bar.close()
    assert "\r" in tty.getvalue() and "|" in tty.getvalue()  # tqdm's redrawn bar
    quiet = io.StringIO()
    bar = progress.progress_bar(total=10, desc="x", stream=quiet, enabled=False)
    bar.update(10)
    bar.close()
    assert quiet.getvalue() == ""


@pytest.mark.parametrize("flag", [[], ["--no-progress"]])
def test_evaluate_prints_progress_lines_into_a_log(tmp_path, flag):
    proc = subprocess.run([sys.executable, "-m", "auv3d.cli", "evaluate", "autopilot",
                           "--scenario", "beginner", "--episodes", "2", "--threads", "1", *flag],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    lines = [x for x in proc.stderr.splitlines() if x.startswith("evaluate beginner: ")]
    if flag:
        assert lines == []
    else:
        assert lines and all("step/s" in x and "ETA" in x for x in lines)
        assert "2/2 episodes done" in lines[-1]
