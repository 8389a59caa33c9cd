"""Run shards in spawned local worker processes, restarted when a worker dies.

`multiprocessing.Pool` waits forever for a task whose worker was killed (the kernel's OOM killer, a
segfault in a native library), so a long `generate --workers W` run could hang with no error.
`ProcessPoolExecutor` notices the death (BrokenProcessPool); the jobs that had not returned are then
resubmitted to a fresh pool, up to ``max_restarts`` times, after which the run stops with an error
naming the unfinished jobs. Finished shards are on disk either way, so the same command resumes.
"""

from __future__ import annotations

import multiprocessing as mp
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool


class WorkerDied(RuntimeError):
    """A worker process died more often than the restart budget allows."""


def run_with_processes(jobs: list, workers: int, on_result, fn=None, max_restarts: int = 3,
                       max_tasks_per_child: int = 16) -> None:
    """Run fn(*job) for every job in ``workers`` spawned processes (fn defaults to factory.run_shard).

    Workers are spawned, not forked (no copied SAPIEN/PyBullet state), and replaced after
    ``max_tasks_per_child`` jobs to bound the memory the simulators leak; not more often, since a
    fresh process pays the renderer's set-up again."""
    if fn is None:
        from randomization.factory import run_shard as fn
    pending = list(range(len(jobs)))
    restarts = 0
    while pending:
        ex = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), max_tasks_per_child=max_tasks_per_child)
        broken = False
        try:
            futures = {ex.submit(fn, *jobs[i]): i for i in pending}
            for f in as_completed(futures):
                try:
                    result = f.result()
                except BrokenProcessPool:
                    broken = True
                    continue
                pending.remove(futures[f])
                on_result(result)
        except BaseException:
            ex.shutdown(wait=False, cancel_futures=True)
            raise
        ex.shutdown(wait=True)
        if broken:
            restarts += 1
            if restarts > max_restarts:
                raise WorkerDied(f"a worker process died {restarts} times (killed, out of memory, or a crash in "
                                 f"a native library); {len(pending)} job(s) did not finish. Finished shards are "
                                 "kept: run the same command again to resume, or with fewer --workers if memory "
                                 "is short")
            print(f"warning: a worker process died; restarting the pool for {len(pending)} unfinished job(s) "
                  f"(restart {restarts} of {max_restarts})", file=sys.stderr)
