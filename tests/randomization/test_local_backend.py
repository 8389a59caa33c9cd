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
