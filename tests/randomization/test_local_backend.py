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


def _tell_and_sleep(folder: str) -> None:
    Path(folder, f"{os.getpid()}.pid").write_text("")
    import time
    time.sleep(120)


def test_workers_end_when_their_parent_is_killed_outright(tmp_path):
    """SIGKILL (or an OOM kill) gives the parent no chance to stop its workers; they must not live on
    as orphans blocked on their queue (seen: two 1 GB evaluation workers an hour after their run)."""
    import signal
    import subprocess
    import sys
    import time

    code = ("from randomization.local_backend import run_with_processes\n"
            "from tests.randomization.test_local_backend import _tell_and_sleep\n"
            f"run_with_processes([({str(tmp_path)!r},)] * 2, 2, print, fn=_tell_and_sleep)\n")
    root = Path(__file__).resolve().parents[2]
    parent = subprocess.Popen([sys.executable, "-c", code], cwd=root)
    try:
        deadline = time.time() + 90
        while len(list(tmp_path.glob("*.pid"))) < 2 and time.time() < deadline:
            time.sleep(0.2)
        workers = [int(p.stem) for p in tmp_path.glob("*.pid")]
        assert len(workers) == 2, "the workers did not start"
    finally:
        parent.send_signal(signal.SIGKILL)
        parent.wait()

    def alive(pid):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        # A zombie (exited, not yet reaped by init) is gone for every purpose here.
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z" if Path(f"/proc/{pid}/stat").exists() else False

    deadline = time.time() + 10
    while any(alive(w) for w in workers) and time.time() < deadline:
        time.sleep(0.2)
    assert not [w for w in workers if alive(w)], "workers outlived their killed parent"
