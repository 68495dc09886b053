"""Independent jobs over worker processes, for studies made of many evaluations (issue 20).

An evaluation of 100 episodes steps one batch of 100 environments, below the size where the
parallel step kernel pays (`envs.core.PARALLEL_MIN_ENVS`), so a study of many evaluations
(`auv3d reproduce`) used one core of a machine with more. `map_jobs` runs them in `workers`
forked processes instead, each with one numba thread, and returns the results in the order of
the jobs: the same values as running them one after another, since every evaluation seeds its
own episodes.

The jobs are not pickled: the pool is forked after they are set, so each worker reads them
(policies, configs) from its copy of the parent's memory; only the job's index goes out and
its result (metrics, rollouts: plain data) comes back. Workers ignore SIGINT: Ctrl-C reaches
the parent, which stops the pool and raises `KeyboardInterrupt` as a serial run would.
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["map_jobs"]

_jobs: tuple[Callable[[Any], Any], Sequence[Any]] | None = None  # read by the forked workers


def _start_worker() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import numba

    numba.set_num_threads(1)


def _run(i: int) -> tuple[int, Any]:
    fn, items = _jobs  # type: ignore[misc]
    return i, fn(items[i])


def map_jobs(fn: Callable[[Any], Any], items: Sequence[Any], workers: int = 1,
             done: Callable[[int, Any], None] | None = None,
             cost: Callable[[Any], float] | None = None) -> list:  # fmt: skip
    """[fn(x) for x in items], in `workers` forked processes when workers > 1 (in this process
    otherwise, or where fork is unavailable). `done(i, result)` is called in this process as
    each job finishes (in completion order: a progress bar's update). `cost(x)`, a guess of
    a job's time, hands the longest out first, so that no long job is left for the end while
    the other workers idle; the results stay in the order of `items`."""
    global _jobs
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    out: list = [None] * len(items)
    order = list(range(len(items)))
    if cost is not None:
        order.sort(key=lambda i: -cost(items[i]))
    workers = min(workers, len(items))
    if workers <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        for i in order:
            out[i] = fn(items[i])
            if done is not None:
                done(i, out[i])
        return out
    _jobs = (fn, items)
    pool = multiprocessing.get_context("fork").Pool(workers, initializer=_start_worker)
    try:
        for i, result in pool.imap_unordered(_run, order):
            out[i] = result
            if done is not None:
                done(i, result)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
        _jobs = None
    return out
