"""numba_cache.py: a read-only install still runs (issue 21, case 4).

The subprocesses make every cache folder numba would choose unwritable by patching numba's
own writability check (`_CacheLocator.ensure_cache_path`, what a read-only source tree and an
unwritable HOME make fail), since the tests may run as root, for whom chmod changes nothing.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

READ_ONLY = """
import os, numba.core.caching as c
real = c._CacheLocator.ensure_cache_path
allowed = os.environ.get("ALLOW_PREFIX")
def ensure(self):  # what an unwritable source tree and HOME do to numba's check
    if not (allowed and self.get_cache_path().startswith(allowed)):
        raise PermissionError(13, "Read-only file system", self.get_cache_path())
    real(self)
c._CacheLocator.ensure_cache_path = ensure
"""


def _run(tmp_path, code: str, allow_tmp: bool) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["TMPDIR"] = str(tmp_path)
    if allow_tmp:
        env["ALLOW_PREFIX"] = str(tmp_path)
    script = READ_ONLY + textwrap.dedent(code)
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          env=env, timeout=300)  # fmt: skip


VERSION = """
import sys
from auv3d.cli import main
sys.argv = ["auv3d", "--version"]
main()
"""


def test_without_a_writable_cache_folder_the_cli_falls_back_to_the_temp_folder(tmp_path):
    proc = _run(tmp_path, VERSION, allow_tmp=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().startswith("auv3d ")
    assert "no locator available" not in proc.stderr
    note = [ln for ln in proc.stderr.splitlines() if ln.startswith("auv3d: ")]
    assert len(note) == 1 and "numba caches compiled code in" in note[0], proc.stderr
    assert str(tmp_path / "auv3d-numba-cache-") in note[0]


def test_the_fallback_cache_really_caches(tmp_path):
    code = """
    import math
    from auv3d.vehicle.current import gauss_markov_step
    print(gauss_markov_step(0.7, 0.0, 0.2, 0.1, 0.1, 0.5, 1.0))
    """
    proc = _run(tmp_path, code, allow_tmp=True)
    assert proc.returncode == 0, proc.stderr
    assert float(proc.stdout) == pytest.approx(0.7 - 0.1 * 0.2 * 0.7)
    cached = list(tmp_path.glob("auv3d-numba-cache-*/vehicle_*/current.gauss_markov_step-*.nbi"))
    assert cached, sorted(str(p) for p in tmp_path.rglob("*"))[:20]


def test_with_no_writable_folder_at_all_caching_is_off_and_said_once(tmp_path):
    proc = _run(tmp_path, VERSION, allow_tmp=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().startswith("auv3d ")
    note = [ln for ln in proc.stderr.splitlines() if ln.startswith("auv3d: ")]
    assert len(note) == 1 and "compiled code is not cached" in note[0], proc.stderr
