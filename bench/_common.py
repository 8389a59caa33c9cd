"""Shared helpers for benchmarks: one-core pinning, warm-up, timing and one JSON line per result."""

from __future__ import annotations

import json
import os
import platform
import time


def pin_one_core() -> None:
    """Run this process (and the threads it starts later) on one CPU core, single-threaded math."""
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["LP_NUM_THREADS"] = "0"  # lavapipe renders in the calling thread
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    try:
        import torch
        torch.set_num_threads(1)
    except ImportError:
        pass
    import cv2
    cv2.setNumThreads(1)


def timeit(fn, min_seconds: float = 1.5, warmup: int = 5, min_iters: int = 10) -> float:
    """Seconds per call of fn(), after warm-up (first calls compile shaders / fill caches)."""
    for _ in range(warmup):
        fn()
    n, t0 = 0, time.perf_counter()
    while n < min_iters or time.perf_counter() - t0 < min_seconds:
        fn()
        n += 1
    return (time.perf_counter() - t0) / n


def timeit_cpu(fn, min_seconds: float = 1.5, warmup: int = 5, min_iters: int = 10) -> tuple[float, float]:
    """(wall, CPU) seconds per call of fn(), after warm-up. On a shared machine the CPU time is what
    the call costs one core: wall time also counts the slices other processes took from it."""
    for _ in range(warmup):
        fn()
    n, t0, c0 = 0, time.perf_counter(), time.process_time()
    while n < min_iters or time.perf_counter() - t0 < min_seconds:
        fn()
        n += 1
    return (time.perf_counter() - t0) / n, (time.process_time() - c0) / n


def emit(name: str, seconds_per_frame: float, frames_per_call: int = 1, **extra) -> None:
    rec = {"name": name, "frames_per_s": round(frames_per_call / seconds_per_frame, 1),
           "ms_per_frame": round(1000 * seconds_per_frame / frames_per_call, 3), **extra,
           "machine": f"{platform.machine()} {os.cpu_count()} cpu", "cores_used": 1}
    print(json.dumps(rec), flush=True)
