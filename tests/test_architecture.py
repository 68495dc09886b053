"""The layering (pyproject.toml's import-linter contract) holds, and the check can fail."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).parent / "lint-imports"

pytestmark = pytest.mark.skipif(not LINT.exists(), reason="import-linter is not installed")


def _lint(src: Path, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(src)}
    return subprocess.run([str(LINT), "--no-cache"], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120)  # fmt: skip


def test_layers_contract_is_kept():
    proc = _lint(ROOT / "src", ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "1 kept, 0 broken" in proc.stdout


def test_every_subpackage_is_a_declared_layer():
    import tomllib

    layers = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    declared = set(layers["contracts"][0]["layers"])
    pkg = ROOT / "src" / "auv3d"
    found = {f"auv3d.{p.name}" for p in pkg.iterdir() if (p / "__init__.py").exists()}
    found |= {f"auv3d.{p.stem}" for p in pkg.glob("*.py") if p.stem not in ("__init__", "__main__")}
    assert found == declared


PLANTED = [
    ("vehicle/rotations.py", "auv3d.cli"),
    ("sim/guidance.py", "auv3d.envs.reward"),
    ("envs/core.py", "auv3d.training.train"),
]


@pytest.mark.parametrize(("lower", "upper"), PLANTED)
def test_a_lower_layer_importing_an_upper_one_breaks_the_contract(tmp_path, lower, upper):
    shutil.copytree(ROOT / "src" / "auv3d", tmp_path / "src" / "auv3d",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nb?"))  # fmt: skip
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    with open(tmp_path / "src" / "auv3d" / lower, "a") as f:
        f.write(f"\nimport {upper}  # planted upward import\n")
    proc = _lint(tmp_path / "src", tmp_path)
    assert proc.returncode != 0
    assert "0 kept, 1 broken" in proc.stdout
    assert upper in proc.stdout
