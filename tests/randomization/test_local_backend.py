"""The local process backend: a worker that dies is replaced and its job rerun, never a hang."""

import os
from pathlib import Path

import pytest

from randomization.local_backend import WorkerDied, run_with_processes


def _die_once(marker: str, value: int) -> dict:
    """A job whose first attempt kills its worker process (as an OOM kill or a segfault would)."""
    if not Path(marker).exists():
        Path(marker).write_text("died")
        os._exit(1)
    return {"value": value, "pid": os.getpid()}


def _always_die(value: int) -> dict:
    os._exit(1)


def _square(value: int) -> int:
    return value * value


def test_jobs_of_a_dead_worker_are_rerun_and_every_result_arrives_once(tmp_path):
    results = []
    jobs = [(str(tmp_path / "marker"), 7)]
    run_with_processes(jobs, 1, results.append, fn=_die_once)
    assert (tmp_path / "marker").read_text() == "died"
    assert [r["value"] for r in results] == [7] and results[0]["pid"] != os.getpid()


def test_results_of_many_jobs_on_two_workers():
    results = []
    run_with_processes([(v,) for v in range(6)], 2, results.append, fn=_square)
    assert sorted(results) == [v * v for v in range(6)]


def test_a_job_that_always_kills_its_worker_stops_with_a_clear_error():
    with pytest.raises(WorkerDied, match="died 2 times.*run the same command again to resume"):
        run_with_processes([(1,)], 1, lambda r: None, fn=_always_die, max_restarts=1)


def test_workers_are_recycled_without_the_max_tasks_per_child_deadlock():
    """CPython 3.11's ProcessPoolExecutor(max_tasks_per_child=K) hangs once a worker retires with jobs
    still queued (gh-115634). Run in a child interpreter with a timeout, so a hang fails the test."""
    import json
    import subprocess
    import sys

    code = ("import json, os\n"
            "from randomization.local_backend import run_with_processes\n"
            "out = []\n"
            "run_with_processes([()] * 7, 1, out.append, fn=os.getpid, max_tasks_per_child=2)\n"
            "print(json.dumps(out))\n")
    root = Path(__file__).resolve().parents[2]
    proc = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    pids = json.loads(proc.stdout.strip().splitlines()[-1])
    assert len(pids) == 7
    # 7 jobs, 2 per process: 4 processes, in order, each pid used at most twice.
    assert len(set(pids)) == 4 and max(pids.count(p) for p in set(pids)) == 2
