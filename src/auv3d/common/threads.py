"""Threads for numba and torch: one place that decides how many, and how they wait.

Every command that computes calls `set_threads(args.threads)` once, before its first
compiled call; library use gets the same rule through `library_threads`, which `auv3d.make`,
`auv3d.make_vec` and the Gymnasium vector env (`gymnasium.make_vec`) call with their
``threads`` argument, else the ``AUV3D_THREADS`` variable, else 0. The default
(``--threads 0``) is the number of CPUs this process may use
(`os.sched_getaffinity`). The load average is not consulted: it counts this process's own
recent past and the command before it, so the second of two identical commands got half the
threads (issue 20).

Threading layer: ``workqueue``, numba's own pool, unless the user sets
``NUMBA_THREADING_LAYER``. Its workers sleep on a semaphore between kernels, where OpenMP's
spin: measured on this 2-core VM (benchmarks/bench_threads.py, benchmarks/bench_train_threads.py,
docs/architecture.md "Threads"), training with 2 numba threads ran at 2,000 env-steps/s with
the omp layer against 16,000-18,000 with workqueue, and on a machine with one core kept busy
the omp layer lost 60 % where workqueue lost a few. Root cause of the omp collapse: numba's
omp pool and PyTorch then share one GNU OpenMP runtime (the first loaded binds both: the
system's libgomp when numba's pool starts before torch is imported, as in the CLI; torch's
bundled copy otherwise); its spinning workers hold the cores that the other's next
parallel region, and the Python thread between them, need. workqueue cannot launch kernels
from two Python threads at once (it aborts the process), so every parallel kernel the package
launches runs under `launch_lock` (the step, `Simulator.step`'s kernel and guidance,
`PathBatch.closest`); code that calls the public batch kernels itself (`sonar.scan_batch`,
`sonar.pool_closeness_batch`, `dynamics.rk4_batch`) from several threads takes it too.

torch: one intra-op thread. The policies are 64-unit MLPs (a rollout batch of 64 rows, an
update minibatch of 1024): a second torch thread gained at most 7 % idle and, being
OpenMP, cost 4-60x with one core busy (docs/architecture.md). BLAS likewise: `set_threads`
limits NumPy's BLAS (OpenBLAS) to one thread through threadpoolctl; its threads spin after
each product on the cores numba's parallel step needs next (evaluating the v1 agent on 100
expert episodes: 9.3 s with OpenBLAS's default pool, 1.2-1.6 s limited to one).
"""

from __future__ import annotations

import os
import threading

__all__ = [
    "DEFAULT_LAYER",
    "TORCH_THREADS",
    "available_cpus",
    "busy_cpus",
    "default_threads",
    "launch_lock",
    "library_threads",
    "load_average",
    "machine_line",
    "prefer_layer",
    "set_threads",
    "start_pool",
    "threading_layer",
]

DEFAULT_LAYER = "workqueue"
TORCH_THREADS = 1
THREADS_ENV = "AUV3D_THREADS"  # library use: the thread count when no `threads=` is given
PIN_ENV = "AUV3D_PIN"  # "0": numba's workers are not bound to CPUs (`start_pool`)
# Held around every parallel kernel launch: workqueue aborts on two concurrent launches.
launch_lock = threading.Lock()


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
    """How many of the available CPUs other work keeps busy (load average, rounded); the
    benchmarks warn with it, the thread default does not use it."""
    load = load_average() if load is None else load
    if load is None:
        return 0
    return min(int(round(load)), available_cpus())


def default_threads() -> int:
    """Threads to start when none are asked for: the CPUs this process may use."""
    return available_cpus()


def prefer_layer() -> None:
    """Choose `DEFAULT_LAYER` for numba's pool unless the user chose one (the
    ``NUMBA_THREADING_LAYER`` variable); no effect once the pool has started."""
    import numba

    if not os.environ.get("NUMBA_THREADING_LAYER") and numba.config.THREADING_LAYER == "default":
        numba.config.THREADING_LAYER = DEFAULT_LAYER


def set_threads(threads: int | None = 0, torch: bool = False) -> int:
    """Use `threads` numba threads, one BLAS thread and (with `torch=True`) `TORCH_THREADS`
    torch threads; 0 or None: `default_threads()`. Returns the number numba uses (at most
    the pool size it started with, ``NUMBA_NUM_THREADS``)."""
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int)):
        raise ValueError(f"--threads must be an integer, got {threads!r}")
    if threads is not None and threads < 0:
        raise ValueError(f"--threads must be >= 0 (0: from the machine), got {threads}")
    import numba
    from threadpoolctl import threadpool_limits

    n = threads or default_threads()
    used = min(n, numba.config.NUMBA_NUM_THREADS)
    start_pool(pin=used > 1)
    numba.set_num_threads(used)
    threadpool_limits(limits=1, user_api="blas")  # module docstring: BLAS threads spin
    if torch:
        import torch as _torch

        _torch.set_num_threads(TORCH_THREADS)  # module docstring: OpenMP under load
    return used


_PINNED: list[int] = []  # numba's workers `start_pool` bound to CPUs


def _thread_ids() -> set[int]:
    try:
        return {int(t) for t in os.listdir("/proc/self/task")}
    except OSError:  # not Linux: nothing to pin
        return set()


def start_pool(pin: bool = True) -> list[int]:
    """Start numba's thread pool if it has not started; with the workqueue layer and `pin`,
    bind each of its workers to a CPU of its own (of those this process may use), in order.
    Returns the pinned workers' thread ids ([] where nothing was pinned).

    Why: workqueue's workers sleep between kernels and are woken by the thread that
    launches one, and a short kernel often ran with both workers on that thread's core.
    Pinned, the batched step of 4096 envs at 2 threads ran 1.19x faster idle (medians 0.98M
    against 0.82M env-steps/s) and 1.11x with one core kept busy by another process; at 1024
    envs with a core busy it ran 0.90x, a pinned worker being unable to leave the busy core
    (benchmarks/measured/pinned_workers.md). Only a pool
    started here is pinned (the workers are the threads that appear with it), and only
    with more than one thread: a pool a process uses with one thread runs its kernels on
    its first worker, and several such processes would share one CPU. ``AUV3D_PIN=0`` in
    the environment leaves the workers where the system puts them (the benchmark's
    baseline, and a way out where binding is unwelcome)."""
    from numba.np.ufunc import parallel

    global _PINNED
    if parallel._is_initialized:
        return _PINNED
    before = _thread_ids()
    parallel._launch_threads()
    workers = sorted(_thread_ids() - before)
    try:
        cpus = sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return _PINNED
    pin = pin and os.environ.get(PIN_ENV, "1").strip() != "0"
    if not (pin and parallel.threading_layer() == "workqueue" and len(cpus) > 1):
        return _PINNED
    for k, tid in enumerate(workers):
        try:
            os.sched_setaffinity(tid, {cpus[k % len(cpus)]})
        except OSError:  # the thread is gone, or affinity is not ours to set
            return _PINNED
    _PINNED = workers
    return _PINNED


def library_threads(threads: int | None = None) -> int:
    """The CLI's thread rule for library calls: `set_threads(threads)`, where None reads the
    ``AUV3D_THREADS`` variable (an integer, 0: from the machine) and, unset, uses 0. Returns
    the numba thread count now in use. Like the CLI's, it sets numba's count for the calling
    Python thread (numba keeps one per thread; a batch stepped from another thread runs with
    that thread's) and the process's BLAS threads."""
    if threads is None:
        raw = os.environ.get(THREADS_ENV, "").strip()
        try:
            threads = int(raw) if raw else 0
        except ValueError:
            raise ValueError(f"{THREADS_ENV} must be an integer >= 0 (0: from the machine), "
                             f"got {raw!r}") from None  # fmt: skip
        if threads < 0:
            raise ValueError(f"{THREADS_ENV} must be >= 0 (0: from the machine), got {threads}")
    elif isinstance(threads, bool) or not isinstance(threads, int) or threads < 0:
        raise ValueError(f"threads must be None or an integer >= 0 (0: from the machine), "
                         f"got {threads!r}")  # fmt: skip
    return set_threads(threads)


prefer_layer()  # at import: library use (auv3d.make, the batch) gets the layer the CLI gets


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
