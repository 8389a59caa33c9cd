"""Run an experiment's stages side by side on the machine's cores.

A stage asks for as many cores as it starts threads or worker processes (`params`: "threads" for trainings, the
preset's `policy.threads`; "workers" for the factory and the evaluator; else 1), and stages run at once while
their cores fit in `--cores`. So with one-thread trainings two of them train at once on two cores, which scale
2.0x on single-threaded work (BENCHMARKS.md), where one after the other they would leave a core idle. A
one-thread training that starts alone with nothing to pair with (the shared encoder everything waits for) gets
every core's thread instead. Two trainings start side by side only where their recorded memory peaks fit
(MemoryBudget). Trainings run in stage processes of their own; everything else, and a stage that asks for every
core, runs in the runner's own process.

What a stage computes does not depend on what runs beside it or in which order: its inputs and seeds are its
key. The order changes only where a stage waits: the first stage in plan order whose dependencies are done and
whose cores are free starts next, so two trainings may run before the evaluations of the first.

A stage process stops when the runner does, however the runner ends (it watches its pipe to the runner), so a
stopped run leaves partial stages that the next run resumes, never a stage running twice.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import os
import signal
import threading
from pathlib import Path

from experiments.stages import StageError, StageStore, machine


# The kinds that run in a stage process of their own: one-thread trainings. The factory and the evaluator run in
# the runner's process (beside a training when they leave it a core), where the evaluator's worker pool stays warm
# across its stages (experiments.steps: a fresh one paid ~35 CPU-s of renderer set-up a stage).
TRAININGS = ("encoder", "policy", "tactile-ae", "cmp")


def machine_cores() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def default_cores() -> int:
    """`run --cores` unset: every core; one stage at a time where torch sees a GPU, since side by side the trainings
    would share its memory (the `paper` preset's are sized for a GPU each)."""
    try:
        import torch

        if torch.cuda.is_available():
            return 1
    except ImportError:
        pass
    return machine_cores()


def demand(st, cores: int) -> int:
    """Cores the stage keeps busy (its threads or worker processes), at most `cores`."""
    n = st.params.get("workers") or st.params.get("threads") or 1
    return max(1, min(int(n), cores))


def _child(root: str, where: dict, st, fn, progress: bool, conn) -> None:
    # A stage process is a child of the fork server, not of the runner, and keeps the server alive: it must
    # notice the runner's end itself. The runner never writes to `conn`, so a read returns only when the
    # runner's end closes, i.e. when it exits or is killed (even by SIGKILL, which leaves it no `finally`).
    finished = threading.Event()
    signal.signal(signal.SIGTERM, _raise_exit)  # as the runner's terminate(): the stage records its attempt

    def watch():
        try:
            conn.recv()
        except (EOFError, OSError):
            pass
        if not finished.is_set():
            os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, daemon=True).start()
    from experiments import steps

    steps.PROGRESS["on"] = progress
    try:
        rec = StageStore(Path(root), _machine=where, _extra=_peak_rss_mb).execute(st, fn)
        finished.set()
        conn.send(("done", rec["seconds"]))
    except BaseException as exc:  # noqa: BLE001 -- reported to the runner, which raises it
        finished.set()
        try:
            conn.send(("error", str(exc) if isinstance(exc, StageError) else f"{type(exc).__name__}: {exc}"))
        except OSError:
            pass  # the runner is gone
    finally:
        steps.close_pools()


def run_stages(todo: list, store: StageStore, fns: dict, cores: int, log, announce, finished, progress: bool) -> None:
    """Execute the stages `todo` (in plan order), up to `cores` cores' worth at once.

    announce(k, st) logs a stage's start (k its 1-based place in `todo`), finished(k, st, seconds) its end;
    log(text) the rest.
    Raises StageError for the first stage that failed, after the stages running beside it have finished.
    """
    if cores <= 1:
        for k, st in enumerate(todo, 1):
            announce(k, st)
            rec = store.execute(st, fns[st.kind])
            finished(k, st, rec["seconds"])
        return
    # Stage processes fork from a clean server process (no torch threads or eval pools to inherit, as a plain
    # fork of this one would), which has imported the stage functions' modules and the libraries the trainings
    # import once, so each starts in milliseconds (a fresh interpreter each took 2-3 s, and its imports 3-4 s more).
    from experiments import steps

    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(sorted({"experiments.steps", *steps.STAGE_PROCESS_IMPORTS,
                                       *(f.__module__ for f in fns.values())}))
    if not store._machine:  # once, here: finding the GPU imports torch, a second a stage process
        store._machine = machine()
    pending = list(enumerate(todo, 1))
    memory = MemoryBudget(store)
    running: dict = {}  # connection -> (k, stage, process, cores)
    error = None
    old_term = signal.signal(signal.SIGTERM, _raise_exit) if _main_thread() else None
    try:
        while pending or running:
            free = cores - sum(c for *_, c in running.values())
            started = False
            for item in list(pending) if error is None else []:
                k, st = item
                need = demand(st, cores)
                if need > free or not _ready(st, store):
                    continue
                if st.kind in TRAININGS and not memory.fits(st, [o for _, o, _, _ in running.values()]):
                    continue
                pending.remove(item)
                announce(k, st)
                started = True
                if need >= cores or st.kind not in TRAININGS:  # here (while any stage process runs on)
                    try:
                        rec = store.execute(st, fns[st.kind])
                        finished(k, st, rec["seconds"])
                    except StageError as exc:
                        error = str(exc)
                        log(f"[{k}/{len(todo)}] {st.kind} {st.label} failed" + ("; waiting for the stages beside it"
                                                                              if running else ""))
                    break
                if "threads" in st.params and not running and not _partner(pending, st, store, free - need, cores,
                                                                            memory):
                    # Alone and with nothing to pair with (the shared encoder, or the last training): all the cores
                    # (a one-thread training stage's threads are not part of its key).
                    st, need = dataclasses.replace(st, params={**st.params, "threads": free}), free
                a, b = ctx.Pipe(duplex=True)
                p = ctx.Process(target=_child, args=(str(store.root), store._machine, st, fns[st.kind], progress, b), daemon=True)
                p.start()
                b.close()
                running[a] = (k, st, p, need)
                break
            if started:
                continue
            if not running:
                if error is None and pending:  # nothing can start and nothing runs: a dependency is missing
                    k, st = pending[0]
                    store.execute(st, fns[st.kind])  # raises StageError naming it
                break
            for conn in mp.connection.wait(list(running)):
                k, st, p, _ = running.pop(conn)
                try:
                    what, value = conn.recv()
                except EOFError:
                    p.join()
                    what, value = "error", f"its process died (exit code {p.exitcode})"
                p.join()
                conn.close()
                if what == "done":
                    rec = store.record(st) or {}
                    if rec.get("peak_rss_mb"):
                        memory.learn(st.kind, st.group, rec["peak_rss_mb"])
                    finished(k, st, value)
                elif error is None:
                    error = value if value.startswith("stage ") else f"stage {st.kind}/{st.name} failed: {value}"
                    log(f"[{k}/{len(todo)}] {st.kind} {st.label} failed; waiting for the stages beside it")
    finally:
        for _, _, p, _ in running.values():
            p.terminate()
        for _, _, p, _ in running.values():
            p.join(timeout=30)
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
    if error is not None:
        raise StageError(error)


def _peak_rss_mb() -> dict:
    """The stage process's own peak resident memory (it ran nothing else), for the record."""
    import resource

    return {"peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)}


def _mem_total_mb() -> float:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("inf")  # not Linux: no memory bound known


class MemoryBudget:
    """Trainings start side by side only where their peaks fit in `share` of the machine's memory (no swap here: a
    `vla` training on the `cpu` corpus peaks at 7.0 GiB of the 23.5, 14.0 before its prefix cache was built in place).
    A training's peak is the one its kind and group (the method) recorded last in this folder (`peak_rss_mb` of a
    stage process's record: the last, not the largest, so that a change of the code's memory shows in the next
    seed), else the largest any training recorded last, else half the machine (none recorded yet: it runs alone and
    records one)."""

    def __init__(self, store: StageStore, total_mb: float | None = None, share: float = 0.8):
        self.total = _mem_total_mb() if total_mb is None else total_mb
        self.budget = share * self.total
        self.peaks: dict = {}
        recorded = [r for r in store.done_records() if r.get("peak_rss_mb") and r["kind"] in TRAININGS]
        for r in sorted(recorded, key=lambda r: r.get("finished", 0.0)):
            self.learn(r["kind"], r.get("group", ""), r["peak_rss_mb"])

    def learn(self, kind: str, group: str, mb: float) -> None:
        self.peaks[(kind, group)] = float(mb)

    def expected(self, st) -> float:
        if (st.kind, st.group) in self.peaks:
            return self.peaks[(st.kind, st.group)]
        return max(self.peaks.values()) if self.peaks else self.total / 2

    def fits(self, st, beside) -> bool:
        return not beside or sum(self.expected(o) for o in beside) + self.expected(st) <= self.budget


def _partner(pending, st, store, free: int, cores: int, memory: MemoryBudget) -> bool:
    """Whether another training could start now beside `st` in `free` cores and the memory left."""
    return any(o is not st and o.kind in TRAININGS and demand(o, cores) <= free and memory.fits(o, [st])
               and _ready(o, store) for _, o in pending)


def _ready(st, store: StageStore) -> bool:
    return all(store.is_done(d) for _, d in st.deps)


def _raise_exit(signum, frame):
    raise SystemExit(128 + signum)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()
