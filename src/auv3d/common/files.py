"""Names and paths of output files: one place that turns a name into a file name, and one check
that an output's parent folders can be folders."""

from __future__ import annotations

import re
from pathlib import Path

__all__ = [
    "POLICY_FILES",
    "check_output_path",
    "check_outside_policies",
    "controller_name",
    "safe_filename",
    "unique_stems",
]

_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]+")
POLICY_FILES = ("policy.npz", "policy.json")
"""A folder holding either is a policy folder (`auv3d.policies.policy`)."""


def safe_filename(name: str) -> str:
    """`name` as one file-name component: path separators and other unsafe characters become
    ``_``, leading dots and underscores go (no ``..``, no hidden files), at most 100
    characters; an empty result is ``unnamed``. ``"../../x/y"`` gives ``"x_y"``."""
    cleaned = _UNSAFE.sub("_", str(name)).lstrip("._")[:100]
    return cleaned or "unnamed"


def controller_name(controller: str | Path) -> str:
    """What a legend or title calls the controller recorded as `controller` (``autopilot`` or
    a policy's path): the agent's folder name, ``<agent> seed<k>`` for one of its seeds, and
    ``PPO`` for the ``policy/`` folder `auv3d train` exports into a run folder (whose name
    repeats the preset, lambda_r and seed that the label shows anyway)."""
    parts = [p for p in Path(str(controller)).parts if p not in ("/", ".")]
    if parts and parts[-1] in POLICY_FILES:
        parts = parts[:-1]
    if not parts:
        return str(controller) or "controller"
    if parts[-1] == "policy":
        return "PPO"
    if len(parts) >= 3 and parts[-2] == "seeds" and re.fullmatch(r"seed\d+", parts[-1]):
        return f"{parts[-3]} {parts[-1]}"
    return parts[-1]


def unique_stems(paths: list[str | Path]) -> list[str]:
    """One file-name stem per path for outputs derived from them: the file's stem, with as
    many parent folders before it (``a_b_ep_000``) as it takes to tell apart files of the
    same name in different folders. The same file twice is a ValueError."""
    resolved = [Path(p).resolve() for p in paths]
    twice = sorted({str(p) for p in paths if resolved.count(Path(p).resolve()) > 1})
    if twice:
        raise ValueError(f"{', '.join(twice)} given more than once")
    depth = [0] * len(paths)

    def stem(i: int) -> str:
        p = resolved[i]
        names = [*[q.name for q in p.parents][: depth[i]][::-1], p.stem]
        return safe_filename("_".join(n for n in names if n))

    while True:
        stems = [stem(i) for i in range(len(paths))]
        clash = [i for i, s in enumerate(stems) if stems.count(s) > 1]
        if not clash:
            return stems
        for i in clash:
            depth[i] += 1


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
