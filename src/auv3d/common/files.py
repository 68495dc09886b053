"""Names and paths of output files: one place that turns a name into a file name, and one check
that an output's parent folders can be folders."""

from __future__ import annotations

import re
from pathlib import Path

__all__ = ["POLICY_FILES", "check_output_path", "check_outside_policies", "safe_filename"]

_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]+")
POLICY_FILES = ("policy.npz", "policy.json")
"""A folder holding either is a policy folder (`auv3d.policies.policy`)."""


def safe_filename(name: str) -> str:
    """`name` as one file-name component: path separators and other unsafe characters become
    ``_``, leading dots and underscores go (no ``..``, no hidden files), at most 100
    characters; an empty result is ``unnamed``. ``"../../x/y"`` gives ``"x_y"``."""
    cleaned = _UNSAFE.sub("_", str(name)).lstrip("._")[:100]
    return cleaned or "unnamed"


def check_output_path(path: str | Path, folder: bool = False) -> Path:
    """`path` if it can be written: none of its existing parents is a file (and, with `folder`,
    nor is `path` itself); otherwise a ValueError naming the file in the way."""
    path = Path(path)
    for parent in [path, *path.parents] if folder else path.parents:
        if parent.exists() and not parent.is_dir():
            raise ValueError(f"{path}: {parent} is a file, not a folder")
    return path


def check_outside_policies(path: str | Path, folder: bool = False) -> Path:
    """`path` if no existing folder it would be written in (`path` itself with `folder`, else
    its parent, and every folder above) is a policy folder; otherwise a ValueError naming it.
    A command's outputs and the files it writes beside them must never land among a policy's
    weights (``render --out P/policy.gif`` once overwrote ``P/policy.npz``)."""
    path = Path(path)
    start = path if folder else path.parent
    for parent in [start, *start.parents]:
        if parent.is_dir() and any((parent / f).is_file() for f in POLICY_FILES):
            raise ValueError(f"{path}: {parent} is a policy folder ({', '.join(POLICY_FILES)});"
                             " write outputs outside it")  # fmt: skip
    return path
