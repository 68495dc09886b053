"""common/threads.py: the thread count from --threads or the machine, and the kernel it picks."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from auv3d.common import threads
from auv3d.envs import core as core_mod


def test_default_threads_leaves_out_busy_cpus(monkeypatch):
    monkeypatch.setattr(threads, "available_cpus", lambda: 8)
    assert threads.default_threads(load=0.2) == 8
    assert threads.default_threads(load=2.6) == 5
    assert threads.default_threads(load=30.0) == 1  # never fewer than one
    monkeypatch.setattr(threads, "load_average", lambda: None)
    assert threads.default_threads() == 8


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
