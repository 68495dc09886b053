"""Threads for numba and torch: one place that decides how many, from `--threads` or the machine.

Every command that computes calls `set_threads(args.threads)` once, before its first
compiled call. The default (``--threads 0``) is the number of CPUs this process may use
(`os.sched_getaffinity`) minus the ones other work already keeps busy (the 1-minute load
average, rounded), at least 1: on a machine whose cores are taken, numba's extra threads
would only wait for a core and slow every batched step down (measured in
`benchmarks/bench_threads.py`; the README's benchmark table has the figures).

Threading layer: numba's own order (tbb, then omp, then workqueue), or the user's
``NUMBA_THREADING_LAYER``. tbb needs the `tbb` wheel, which the project does not install, so
on Linux this is ``omp`` (libgomp, part of the GCC runtime). Measured under load
(`benchmarks/bench_threads.py`, 2 CPUs, one kept busy), omp and workqueue were within the
machine's noise of each other; omp is kept because it is thread-safe, while workqueue aborts
the process when two Python threads launch parallel kernels at once. What decides speed on a
busy machine is the thread count, set here.

BLAS: `set_threads` also limits NumPy's BLAS (OpenBLAS) to one thread, through threadpoolctl.
The only matrix products here are the policies' small MLPs (a batch of about 100 observations
through 64-unit layers), which gain nothing from threads; but OpenBLAS's threads spin after
each product, on the cores numba's parallel step needs next. Measured on this 2-core VM, idle:
evaluating the v1 agent on 100 expert episodes took 9.3 s with two numba threads and
OpenBLAS's default pool, 1.5-1.7 s on one numba thread, and 1.2-1.6 s with two numba threads
and BLAS limited to one (three runs).
"""

from __future__ import annotations

import os

__all__ = [
    "available_cpus",
    "busy_cpus",
    "default_threads",
    "load_average",
    "machine_line",
    "set_threads",
    "threading_layer",
]


def available_cpus() -> int:
    """CPUs this process may run on (its affinity mask; all CPUs where that is unknown)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def load_average() -> float | None:
    """The 1-minute load average, or None where the system has none."""
    try:
        return os.getloadavg()[0]
    except (AttributeError, OSError):  # pragma: no cover - not Unix
        return None


def busy_cpus(load: float | None = None) -> int:
    """How many of the available CPUs other work keeps busy (load average, rounded)."""
    load = load_average() if load is None else load
    if load is None:
        return 0
    return min(int(round(load)), available_cpus())


def default_threads(load: float | None = None) -> int:
    """Threads worth starting now: available CPUs minus busy ones, at least 1."""
    return max(available_cpus() - busy_cpus(load), 1)


def set_threads(threads: int | None = 0, torch: bool = False) -> int:
    """Use `threads` numba threads (and torch threads with `torch=True`), and one BLAS
    thread; 0 or None: the machine's `default_threads()`. Returns the number numba uses (at
    most the pool size it started with, ``NUMBA_NUM_THREADS``)."""
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int)):
        raise ValueError(f"--threads must be an integer, got {threads!r}")
    if threads is not None and threads < 0:
        raise ValueError(f"--threads must be >= 0 (0: from the machine), got {threads}")
    import numba
    from threadpoolctl import threadpool_limits

    n = threads or default_threads()
    used = min(n, numba.config.NUMBA_NUM_THREADS)
    numba.set_num_threads(used)
    threadpool_limits(limits=1, user_api="blas")  # module docstring: BLAS threads spin
    if torch:
        import torch as _torch

        _torch.set_num_threads(n)
    return used


def threading_layer() -> str:
    """The threading layer numba runs (starting its pool if needed)."""
    from numba.np.ufunc import parallel

    parallel._launch_threads()
    return parallel.threading_layer()


def machine_line() -> str:
    """One line for reports: CPUs, load, numba threads and layer."""
    import numba

    load = load_average()
    load_s = "unknown" if load is None else f"{load:.2f}"
    return (f"{available_cpus()} CPUs (of {os.cpu_count()}), load average {load_s}; numba "
            f"threads {numba.get_num_threads()} ({threading_layer()})")  # fmt: skip
