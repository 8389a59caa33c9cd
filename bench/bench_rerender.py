"""Benchmark: the pose record's cost, and `tacsim dataset rerender` against `tacsim generate` for the same
corpus, with the physics share beside both, in one run on one core (issue 32, requirements 1 and 5).

    .venv/bin/python bench/bench_rerender.py                 # tiny: 1 episode, 40 steps, 32 px, touch at 0.25
    .venv/bin/python bench/bench_rerender.py --real [--episodes 4] [--task PegInHole] [--mode full]

1. The pose record: the factory's own episode loop (`factory.run_episode`) for the corpus's episodes in
   this process, physics timed inside `run_control_step`; then the same shard written with and without
   the pose record, in alternation, `--rounds` times each. One JSON line: the record's bytes per frame,
   the writer's extra milliseconds per frame (medians), the capture's per frame, and the physics share
   of the episode loop.
2. `tacsim generate` of the corpus and `tacsim dataset rerender` of it (the source's own draws: the
   cameras again, bit for bit) and with `--dr visual`, each as a `tacsim` process (start-up and the
   renderer's set-up included). One JSON line each; the rerender lines carry `x_generate` (their
   frames/s over generate's) and `x_needed`, 1 / (1 - physics share): a rerender that drops only the
   physics would be that much faster than generate.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from bench._common import pin_one_core  # noqa: E402

pin_one_core()  # the child processes inherit the one core and the single-threaded maths

TINY = {"episodes": 1, "max_steps": 40, "camera_size": 32, "tactile_scale": 0.25}


def _run(args: list[str]) -> tuple[float, dict]:
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "tacsim.cli.main", *args], cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"tacsim {' '.join(args)} failed ({p.returncode}): {p.stderr[-2000:]}")
    return wall, json.loads(p.stdout.strip().splitlines()[-1])


def pose_record_cost(cfg, rounds: int, work: Path) -> dict:
    """The pose record's bytes and writer time per frame, and the physics share, from the factory's loop."""
    import tasks.env
    from randomization import factory
    from randomization.dataset import layout
    from randomization.dataset.writer import write_shard
    from tacsim.scene_record import SceneRecorder
    physics_s = [0.0]
    control_step = tasks.env.run_control_step

    def timed_control_step(t):
        t0 = time.perf_counter()
        control_step(t)
        physics_s[0] += time.perf_counter() - t0

    task = cfg.tasks[0]
    plan = factory.plan_shards(dataclasses.replace(cfg, shard_size=cfg.episodes))[0]
    tasks.env.run_control_step = timed_control_step  # the env's step looks the name up in tasks.env
    try:
        env = factory.make_env(cfg, task)
        recorder = SceneRecorder(env.world, env.cameras)
        factory.run_episode(env, cfg, plan, plan.episodes[0], None, recorder)  # warm-up: the renderer's set-up
        physics_s[0] = 0.0
        t0 = time.perf_counter()
        records = [factory.run_episode(env, cfg, plan, ep, None, recorder)[0] for ep in plan.episodes]
        loop_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        for _ in range(200):
            recorder.capture()
        capture_ms = (time.perf_counter() - t0) / 200 * 1e3
        feats = factory.features_for(cfg, env)
        fps = env.config.control_hz
    finally:
        tasks.env.run_control_step = control_step
    env.close()
    frames = sum(r.length for r in records)
    bare = [dataclasses.replace(r, poses=None) for r in records]
    times = {"with": [], "without": []}
    for rnd in range(rounds):
        for name, recs in (("with", records), ("without", bare)):
            t0 = time.perf_counter()
            write_shard(work / f"{name}-{rnd}", 0, recs, feats, fps, {})
            times[name].append(time.perf_counter() - t0)
    size = (work / "with-0" / layout.pose_record_path(0)).stat().st_size
    share = physics_s[0] / loop_s
    return {"name": f"rerender/pose-record/{cfg.mode}", "task": task, "frames": frames,
            "entities": len(recorder.layout.entities), "values_per_frame": recorder.layout.width,
            "record_bytes_per_frame": round(size / frames, 1),
            "raw_bytes_per_frame": 4 * recorder.layout.width,
            "writer_ms_per_frame_with": round(statistics.median(times["with"]) / frames * 1e3, 3),
            "writer_ms_per_frame_without": round(statistics.median(times["without"]) / frames * 1e3, 3),
            "writer_extra_ms_per_frame": round((statistics.median(times["with"]) - statistics.median(times["without"]))
                                               / frames * 1e3, 3),
            "capture_ms_per_frame": round(capture_ms, 3),
            "episode_loop_ms_per_frame": round(loop_s / frames * 1e3, 1),
            "physics_share": round(share, 3), "rounds": rounds, "cores_used": 1}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="PegInHole")
    ap.add_argument("--mode", default="full", choices=("full", "cmp"))
    ap.add_argument("--real", action="store_true",
                    help="the default sizes (96 px cameras, full-size touch, whole episodes) instead of the tiny ones")
    ap.add_argument("--episodes", type=int, default=None, help="episodes (default: 1 tiny, 4 real)")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    from randomization.cli import resolve_tasks
    from randomization.factory import GenerateConfig
    from randomization.specs import RandomizationSpec
    sizes = {} if args.real else dict(TINY)
    sizes["episodes"] = args.episodes or (4 if args.real else TINY["episodes"])
    task = resolve_tasks(args.task)[0]
    machine = f"{platform.machine()} {os.cpu_count()} cpu"
    work = Path(tempfile.mkdtemp(prefix="bench_rerender_"))
    try:
        cfg = GenerateConfig(tasks=(task,), out=str(work / "unused"), mode=args.mode, keep_failures=True, seed=0,
                             spec=RandomizationSpec(dr=("physics", "tactile")), **sizes)
        cost = pose_record_cost(cfg, args.rounds, work)
        print(json.dumps({**cost, "machine": machine}), flush=True)
        flags = ["--keep-failures", "--dr", "physics,tactile", "--seed", "0", "--mode", args.mode,
                 "--episodes", str(sizes["episodes"])]
        for k in ("max_steps", "camera_size", "tactile_scale"):
            if k in sizes:
                flags += [f"--{k.replace('_', '-')}", str(sizes[k])]
        src = work / "generated"
        wall, out = _run(["generate", "--task", task, *flags, "--out", str(src)])
        gen_fps = out["frames"] / wall
        print(json.dumps({"name": f"rerender/generate-{args.mode}", "frames": out["frames"], "episodes": out["episodes"],
                          "seconds": round(wall, 1), "frames_per_s": round(gen_fps, 2), "cores_used": 1,
                          "machine": machine}), flush=True)
        needed = 1 / max(1e-9, 1 - cost["physics_share"])
        for name, extra in (("rerender/same-draws", []), ("rerender/dr-visual", ["--dr", "visual", "--seed", "1"])):
            dst = work / name.replace("/", "-")
            wall, res = _run(["dataset", "rerender", str(src), "--out", str(dst), *extra])
            fps = res["frames"] / wall
            print(json.dumps({"name": name, "frames": res["frames"], "episodes": res["episodes"],
                              "seconds": round(wall, 1), "frames_per_s": round(fps, 2),
                              "x_generate": round(fps / gen_fps, 2), "x_needed": round(needed, 2),
                              "physics_share": cost["physics_share"], "cores_used": 1, "machine": machine}), flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
