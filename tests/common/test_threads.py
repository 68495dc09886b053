"""common/threads.py: the thread count from --threads or the machine, and the kernel it picks."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numba
import numpy as np
import pytest

from auv3d.common import threads
from auv3d.envs import core as core_mod


def test_default_threads_are_the_usable_cpus_whatever_the_load(monkeypatch):
    # the load average counts this process's own past: the default must not read it
    monkeypatch.setattr(threads, "available_cpus", lambda: 8)
    for load in (0.2, 2.6, 30.0, None):
        monkeypatch.setattr(threads, "load_average", lambda load=load: load)
        assert threads.default_threads() == 8


def test_busy_cpus_counts_the_load_for_the_benchmark_warning(monkeypatch):
    monkeypatch.setattr(threads, "available_cpus", lambda: 8)
    assert threads.busy_cpus(load=2.6) == 3
    assert threads.busy_cpus(load=30.0) == 8


def test_the_pool_runs_the_default_layer_unless_the_user_chose_one():
    # workqueue: its workers sleep between kernels where OpenMP's spin (module docstring)
    expected = os.environ.get("NUMBA_THREADING_LAYER") or threads.DEFAULT_LAYER
    if expected in ("workqueue", "omp", "tbb"):
        assert threads.threading_layer() == expected


def test_torch_gets_one_thread(monkeypatch):
    torch = pytest.importorskip("torch")
    before, nb = torch.get_num_threads(), numba.get_num_threads()
    try:
        torch.set_num_threads(2)
        threads.set_threads(2, torch=True)
        assert torch.get_num_threads() == threads.TORCH_THREADS == 1
    finally:
        torch.set_num_threads(before)
        numba.set_num_threads(nb)


def test_parallel_kernels_launch_from_two_python_threads_at_once():
    # workqueue aborts the process on concurrent launches; launch_lock serialises them
    from concurrent.futures import ThreadPoolExecutor

    n = core_mod.PARALLEL_MIN_ENVS
    batches = [core_mod.AUVBatch(n, "beginner") for _ in range(2)]
    for b in batches:
        for i in range(n):
            b.seed_env(i, i)
            b.reset_env(i)

    def run(b):
        for _ in range(50):
            b.step(np.zeros((n, 2)))
        return b.arrays.obs.copy()

    before = numba.get_num_threads()
    try:
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        with ThreadPoolExecutor(2) as ex:
            a, b = ex.map(run, batches)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(a, b)  # same seeds, same rollout


@pytest.mark.parametrize("bad", [-1, 1.5, "2", True])
def test_bad_thread_counts_are_refused(bad):
    with pytest.raises(ValueError, match="--threads"):
        threads.set_threads(bad)


def test_set_threads_sets_numba_and_caps_at_the_pool():
    before = numba.get_num_threads()
    try:
        assert threads.set_threads(1) == 1
        assert numba.get_num_threads() == 1
        pool = numba.config.NUMBA_NUM_THREADS
        assert threads.set_threads(pool + 5) == pool
    finally:
        numba.set_num_threads(before)


def test_set_threads_leaves_blas_one_thread():
    # the policies' matrix products must not start BLAS threads beside numba's (module doc)
    from threadpoolctl import threadpool_info, threadpool_limits

    blas = [p for p in threadpool_info() if p["user_api"] == "blas"]
    assert blas, "NumPy's BLAS is not visible to threadpoolctl"
    before = numba.get_num_threads()
    try:
        threads.set_threads(2)
        assert {p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"} == {1}
    finally:
        numba.set_num_threads(before)
        threadpool_limits(limits=max(p["num_threads"] for p in blas), user_api="blas")


def test_machine_line_names_load_and_layer():
    line = threads.machine_line()
    assert "load average" in line and "numba threads" in line
    assert threads.threading_layer() in line


def test_one_thread_runs_the_serial_kernel_even_for_a_large_batch(monkeypatch):
    n = core_mod.PARALLEL_MIN_ENVS
    batch = core_mod.AUVBatch(n, "beginner")
    for i in range(n):
        batch.seed_env(i, i)
        batch.reset_env(i)
    called = []
    parallel = core_mod._step_parallel

    def spy(*args):
        called.append(True)
        return parallel(*args)

    monkeypatch.setattr(core_mod, "_step_parallel", spy)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        batch.step(np.zeros((n, 2)))
        assert not called
        if numba.config.NUMBA_NUM_THREADS > 1:
            numba.set_num_threads(2)
            batch.step(np.zeros((n, 2)))
            assert called
    finally:
        numba.set_num_threads(before)


def test_small_batches_run_the_serial_kernel():
    assert core_mod.AUVBatch(core_mod.PARALLEL_MIN_ENVS - 1, "beginner")._parallel is False
    assert core_mod.AUVBatch(1, "beginner")._parallel is False


def _busy_jiffies() -> int:
    """CPU time [clock ticks] all processes have used since boot (/proc/stat)."""
    fields = [int(v) for v in Path("/proc/stat").read_text().split("\n")[0].split()[1:]]
    return sum(fields) - fields[3] - fields[4]  # all but idle and iowait


@pytest.mark.alone  # a timing check: make test runs it after the rest, alone
def test_training_at_two_threads_is_not_slower_than_at_one():
    # issue 20: with the omp layer, torch beside numba's pool trained 8x slower at 2
    # threads (ratio 0.12-0.36 measured). A subprocess, so that numba's pool starts before
    # torch is imported, as in `auv3d train`; best of interleaved measurements. The
    # figure is an idle-machine one: when other processes took CPU meanwhile, it says so
    # and skips (with a core busy, 2 threads lose a little to 1 with any threading layer).
    import json
    import resource
    import subprocess
    import sys

    if numba.config.NUMBA_NUM_THREADS < 2 or threads.available_cpus() < 2:
        pytest.skip("fewer than 2 CPUs or pool threads here")
    if not Path("/proc/stat").exists():
        pytest.skip("no /proc/stat to tell an idle machine")
    script = Path(__file__).parents[2] / "benchmarks" / "bench_train_threads.py"
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_NUM_THREADS"}
    ticks = os.sysconf("SC_CLK_TCK")
    own0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    busy0, t0 = _busy_jiffies(), time.monotonic()
    out = subprocess.run(
        [sys.executable, "-c", f"import json, runpy; m = runpy.run_path({str(script)!r}); "
         "print(json.dumps(m['measure'](rounds=4, rollouts=1)))"],
        capture_output=True, text=True, env=env, timeout=300, check=True,
    )  # fmt: skip
    busy, wall = (_busy_jiffies() - busy0) / ticks, time.monotonic() - t0
    own1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    own = own1.ru_utime + own1.ru_stime - own0.ru_utime - own0.ru_stime
    others = (busy - own) / wall  # cores other processes kept busy meanwhile
    res = json.loads(out.stdout.strip().splitlines()[-1])
    if others > 0.3:
        pytest.skip(f"the machine was busy ({others:.1f} cores of other work): ratio "
                    f"{res['ratio']:.2f} is no idle figure")  # fmt: skip
    assert res["ratio"] >= 0.9, res


def test_workqueue_workers_are_pinned_one_per_cpu_only_with_several_threads():
    # start_pool: a fresh process each (the pool starts once); pinning is Linux-only
    import subprocess
    import sys

    if threads.available_cpus() < 2 or not Path("/proc/self/task").exists():
        pytest.skip("fewer than 2 CPUs, or not Linux")
    code = ("import os, sys; from auv3d.common import threads; "
            "threads.set_threads(int(sys.argv[1])); "
            "print([sorted(os.sched_getaffinity(t)) for t in threads._PINNED])")  # fmt: skip
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_NUM_THREADS", "AUV3D_PIN",
                                                            "NUMBA_THREADING_LAYER")}  # fmt: skip

    def pinned(n, **extra):
        out = subprocess.run([sys.executable, "-c", code, str(n)], capture_output=True,
                             text=True, env={**env, **extra}, timeout=120, check=True)  # fmt: skip
        return eval(out.stdout.strip().splitlines()[-1])

    cpus = sorted(os.sched_getaffinity(0))
    got = pinned(2)
    assert len(got) == min(numba.config.NUMBA_NUM_THREADS, os.cpu_count())
    assert [c[0] for c in got[: len(cpus)]] == cpus[: len(got)]  # one CPU each, in order
    assert all(len(c) == 1 for c in got)
    assert pinned(1) == []  # one thread: its kernels' worker is left to the system
    assert pinned(2, AUV3D_PIN="0") == []
    assert pinned(2, NUMBA_THREADING_LAYER="omp") == []  # OpenMP binds its own
