"""`common.parallel.map_jobs`: the results of a serial run, in job order, from other processes."""

import os
from pathlib import Path

import pytest

from auv3d.common.parallel import map_jobs


def _square_and_pid(x):
    return x * x, os.getpid()


def test_results_in_job_order_from_worker_processes():
    seen = []
    out = map_jobs(_square_and_pid, list(range(12)), workers=2, done=lambda i, r: seen.append(i))
    assert [r[0] for r in out] == [x * x for x in range(12)]
    assert sorted(seen) == list(range(12))  # every job reported once, as it finished
    assert os.getpid() not in {r[1] for r in out}


def test_one_worker_runs_here_and_unpicklable_jobs_are_fine():
    table = {"a": lambda: 1}  # a lambda cannot be pickled: forked workers read it, not a pipe
    assert map_jobs(lambda k: (table[k](), os.getpid()), ["a"], workers=1) == [(1, os.getpid())]
    assert [r[0] for r in map_jobs(lambda k: (table[k](), 0), ["a", "a"], workers=2)] == [1, 1]


def test_a_failing_job_raises_in_the_caller():
    def fail(x):
        if x == 3:
            raise ValueError("job 3 broke")
        return x

    with pytest.raises(ValueError, match="job 3 broke"):
        map_jobs(fail, list(range(6)), workers=2)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_workers_must_be_a_positive_integer(bad):
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        map_jobs(abs, [1], workers=bad)


def test_ctrl_c_stops_the_workers_and_raises_in_the_parent(tmp_path):
    """SIGINT to the parent (the workers ignore it): the pool is terminated, the parent raises
    KeyboardInterrupt at once, and no worker is left behind."""
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "run.py"
    script.write_text(
        "import os, time\n"
        "from auv3d.common.parallel import map_jobs\n"
        "def job(x):\n"
        "    os.write(1, f'worker {os.getpid()}\\n'.encode())  # one write: never interleaved\n"
        "    time.sleep(30)\n"
        "try:\n"
        "    map_jobs(job, list(range(4)), workers=2)\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', flush=True)\n"
        "    raise SystemExit(130)\n"
    )
    default_sigint = lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)  # noqa: E731
    p = subprocess.Popen(
        [sys.executable, str(script)], stdout=subprocess.PIPE, text=True, preexec_fn=default_sigint
    )  # (as in test_cli.py)
    workers = [int(p.stdout.readline().split()[1]) for _ in range(2)]  # both have started
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    rest, _ = p.communicate(timeout=20)
    assert p.returncode == 130 and "interrupted" in rest
    assert time.monotonic() - t0 < 10  # not after the 30 s jobs
    assert not any(Path(f"/proc/{w}").exists() for w in workers)
