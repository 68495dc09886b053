"""Where numba caches compiled code, when neither of its own places can be written.

Every compiled function of the package is ``@njit(cache=True)``. Numba picks the cache folder
when the decorator runs (at import), from its locators in turn: ``NUMBA_CACHE_DIR``, the
``__pycache__`` folder beside the source, the user's cache folder (``~/.cache/numba``); with
none writable (a read-only install under a user whose home is not writable) every import
failed with ``RuntimeError: cannot cache function ...: no locator available``, so not even
``auv3d --version`` ran. `ensure_cache_dir` asks numba's own locators, before the package's
first compiled function is defined, and only if none works points ``NUMBA_CACHE_DIR`` at a
private folder under the system's temporary folder (said once on stderr); if even that
cannot be written, compiled code is not cached at all (also said once).
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

__all__ = ["ensure_cache_dir"]

_done = False


def _probe() -> None:  # a function in this package's tree, for numba's locators to place
    pass


def _has_locator() -> bool:
    """Whether numba can cache a function of this package: its own search (the locators in
    turn, or those of ``NUMBA_CACHE_LOCATOR_CLASSES``), as ``cache=True`` runs it."""
    from numba.core.caching import FunctionCache

    try:
        FunctionCache(_probe)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        return False
    return True


def _writable_dir(path: Path) -> bool:
    try:
        path.mkdir(mode=0o700, parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
        return True
    except OSError:
        return False


def ensure_cache_dir() -> str | None:
    """Make ``cache=True`` work wherever the package is installed; returns the fallback folder
    it chose (None when numba's own places work or caching is off). Idempotent."""
    global _done
    if _done:
        return None
    _done = True
    from numba.core import config

    if _has_locator():
        return None
    user = os.getuid() if hasattr(os, "getuid") else os.environ.get("USERNAME", "user")
    fallback = Path(tempfile.gettempdir()) / f"auv3d-numba-cache-{user}"
    if _writable_dir(fallback):
        config.CACHE_DIR = str(fallback)  # read by numba's first locator at each decoration
        os.environ["NUMBA_CACHE_DIR"] = str(fallback)  # and by subprocesses (Ray, workers)
        if _has_locator():
            print(f"auv3d: the package folder and the user's cache folder cannot be written; "
                  f"numba caches compiled code in {fallback} (set NUMBA_CACHE_DIR to choose)",
                  file=sys.stderr)  # fmt: skip
            return str(fallback)
    _disable_caching()
    print("auv3d: no writable folder for numba's cache (package, user cache, temporary "
          "folder); compiled code is not cached and is compiled again in every process",
          file=sys.stderr)  # fmt: skip
    return None


def _disable_caching() -> None:
    """``cache=True`` becomes a no-op in this process: the dispatcher keeps its null cache."""
    from numba.core.dispatcher import Dispatcher

    Dispatcher.enable_caching = lambda self: None
