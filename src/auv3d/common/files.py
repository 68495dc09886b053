"""Names and paths of output files: one place that turns a name into a file name, and one check
that an output's parent folders can be folders."""

from __future__ import annotations

import re
from pathlib import Path

__all__ = ["check_output_path", "safe_filename"]

_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]+")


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
