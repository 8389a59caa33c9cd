"""Run shards in spawned local worker processes, recycled after a few shards and replaced when one dies.

Why not a plain pool:
- `multiprocessing.Pool` waits forever for a task whose worker was killed (the kernel's OOM killer, a
  segfault in a native library), so a long `generate --workers W` run could hang with no error.
- `ProcessPoolExecutor(max_tasks_per_child=K)` deadlocks on CPython 3.11-3.13 as soon as a worker retires
  at its limit while jobs are still queued (CPython gh-115634: no replacement is spawned, and the
  executor waits on no workers forever). A 240-episode run hung that way.

So every worker slot is its own one-process `ProcessPoolExecutor` with at most one job in flight: the
slot's executor is shut down and a fresh one started after ``max_tasks_per_child`` jobs (to bound what
the simulators leak), or when its process died (BrokenProcessPool). A died job goes back to the queue, up
to ``max_restarts`` deaths in all, after which the run stops with an error naming what is unfinished.
Finished shards are on disk either way, so the same command resumes.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool


class WorkerDied(RuntimeError):
    """A worker process died more often than the restart budget allows."""


# A worker is one of W processes sharing W cores: its libraries must not spawn threads of their own.
# Lavapipe renders on as many threads as there are cores by default, so one worker used 114 % of a core
# and two slowed each other's episodes by ~18 % (tacsim eval, PegInHole expert); BLAS pools likewise.
# Read by Mesa when SAPIEN creates its device and by numpy/torch at import, both after this runs.
# A user's own setting wins.
WORKER_THREAD_ENV = {"LP_NUM_THREADS": "0", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _init_worker() -> None:
    # Ctrl-C reaches the whole process group. The parent alone handles it (stops the run and says how
    # to resume); a worker would otherwise print its own KeyboardInterrupt traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for k, v in WORKER_THREAD_ENV.items():
        os.environ.setdefault(k, v)
    _exit_with_parent(os.getppid())


PARENT_POLL_S = 1.0


def _exit_with_parent(parent: int) -> None:
    """A parent killed outright (SIGTERM, SIGKILL, out of memory) cannot stop its workers, and a spawned
    worker blocks on its job queue forever: seen as two orphans holding a GB each an hour after their
    run was killed. A daemon thread ends the worker once it is re-parented. Its unfinished job lies in
    a temporary folder that the next run sweeps."""
    import threading

    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


class _Slot:
    """One worker process (a one-process executor) and how many jobs it has run."""

    def __init__(self):
        self.executor = ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"), initializer=_init_worker)
        self.jobs_run = 0

    def close(self, wait_: bool = True) -> None:
        self.executor.shutdown(wait=wait_, cancel_futures=True)

    def kill(self) -> None:
        """Stop the worker now (an interrupted or failed run): its unfinished shard is written to a
        temporary folder that the next run sweeps, so nothing finished is lost. The executor keeps its
        processes in a private mapping; there is no public way to stop a running job."""
        for proc in list(getattr(self.executor, "_processes", {}).values()):
            proc.terminate()
        self.close(wait_=False)


class WorkerPool:
    """Worker slots that live across several batches of jobs (the factory's rounds): a round after the
    first reuses the warm processes instead of paying each one's renderer set-up again.

    Args:
        workers: processes at most (slots are started as a batch needs them).
        fn: the job function, a module-level function the spawned workers can import (the factory passes
            its run_shard, the evaluator its run_job): this module runs jobs and knows none of them.
        max_restarts: worker deaths allowed over the pool's life, then WorkerDied.
        max_tasks_per_child: jobs a process runs before it is replaced (bounds what the simulators leak).
    """

    def __init__(self, workers: int, fn, max_restarts: int = 3, max_tasks_per_child: int = 16):
        if workers < 1 or max_tasks_per_child < 1:
            raise ValueError(f"workers and max_tasks_per_child must be at least 1, got {workers}, {max_tasks_per_child}")
        self.fn, self.workers = fn, workers
        self.max_restarts, self.max_tasks_per_child = max_restarts, max_tasks_per_child
        self.slots: list[_Slot] = []
        self.deaths = 0

    def run(self, jobs: list, on_result) -> None:
        """Run fn(*job) for every job and call on_result(result) here as each finishes (completion order).
        On any exception (Ctrl-C included) every worker is stopped and the exception propagates."""
        queue = deque(range(len(jobs)))
        while len(self.slots) < min(self.workers, len(jobs)):
            self.slots.append(_Slot())
        slots = self.slots
        in_flight = {}  # future -> (slot, job index)
        try:
            while queue or in_flight:
                busy = {s for s, _ in in_flight.values()}
                for slot in slots:
                    if queue and slot not in busy:
                        i = queue.popleft()
                        in_flight[slot.executor.submit(self.fn, *jobs[i])] = (slot, i)
                done, _ = wait(list(in_flight), return_when=FIRST_COMPLETED)
                for f in done:
                    slot, i = in_flight.pop(f)
                    slot.jobs_run += 1
                    try:
                        result = f.result()
                    except BrokenProcessPool:
                        self.deaths += 1
                        queue.appendleft(i)
                        if self.deaths > self.max_restarts:
                            raise WorkerDied(
                                f"a worker process died {self.deaths} times (killed, out of memory, or a crash in a "
                                f"native library); {len(queue) + len(in_flight)} job(s) did not finish. Finished "
                                "shards are kept: run the same command again to resume, or with fewer --workers if "
                                "memory is short") from None
                        print(f"warning: a worker process died; its job goes to a fresh process (death "
                              f"{self.deaths} of at most {self.max_restarts})", file=sys.stderr)
                        slot.jobs_run = self.max_tasks_per_child  # replace it below
                    else:
                        on_result(result)
                    if slot.jobs_run >= self.max_tasks_per_child:
                        slot.close()
                        slots[slots.index(slot)] = _Slot()
        except BaseException:
            self.kill()
            raise

    def kill(self) -> None:
        for slot in self.slots:
            slot.kill()
        self.slots = []

    def close(self) -> None:
        for slot in self.slots:
            slot.close()
        self.slots = []


def run_with_processes(jobs: list, workers: int, on_result, fn, max_restarts: int = 3,
                       max_tasks_per_child: int = 16) -> None:
    """Run fn(*job) for every job (fn: a module-level function, as for `WorkerPool`) in ``workers``
    spawned processes and call on_result(result) in the calling process as each finishes (in completion order).

    Workers are spawned, not forked (no copied SAPIEN/PyBullet state), and replaced after
    ``max_tasks_per_child`` jobs; not more often, since a fresh process pays the renderer's set-up again.
    One batch; `WorkerPool` keeps the processes for several."""
    pool = WorkerPool(workers, fn, max_restarts, max_tasks_per_child)
    try:
        pool.run(jobs, on_result)
    finally:
        pool.close()
