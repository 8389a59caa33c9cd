"""Benchmark: the data factory, full and cmp mode, 1 and 2 workers (episodes/hour, frames/s, bytes/frame).

    .venv/bin/python bench/bench_factory.py [--episodes 4] [--task PegInHole]

Each configuration generates a fresh dataset into a temporary folder with the default sizes
(96 x 96 cameras, 240 x 320 touch) and reports the wall time of the whole `generate` call
(process start-up and shader compilation included, as a user sees it).

The last row, `factory/physics-floor`, replays the same episodes in this process through the
factory's own env and episode loop (`make_env`, `run_episode`: the GelSight sensor on, so the gel's
compliant contact is in the grasp, and the same visual + physics + tactile randomization) without
writing, and times the physics alone (`run_control_step`: the controller and PyBullet's substeps):
`frames_per_s` is frames / physics seconds, the rate physics allows, an upper bound for every mode on
this machine. `loop_frames_per_s` is the whole in-process loop (physics, pictures, optics, expert,
recording; no encoding or writing). (Before 2026-12-15 this row ran the expert with touch off, a
rigid gel, and physics randomization only: other physics than the factory's.)

    .venv/bin/python bench/bench_factory.py --floor-only --episodes 4

    .venv/bin/python bench/bench_factory.py --breakdown --episodes 6 [--mode cmp]

prints where a warm worker's frame goes instead (ms per recorded frame: physics, pictures, optics,
video encodes, the rest), from cProfile over one shard run in this process after a warm-up shard
(the renderer's set-up is paid there). cProfile inflates Python-heavy stages by ~10-30 %, so read
it for shares; the frames/s line without the profiler is printed beside it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from randomization.specs import RandomizationSpec  # noqa: E402

# The randomization of every row, the physics floor's included.
FACTORY_SPEC = RandomizationSpec(dr=("visual", "physics", "tactile"))


def dir_bytes(root: Path, sub: str = "") -> int:
    return sum(p.stat().st_size for p in (root / sub).rglob("*") if p.is_file())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--task", default="PegInHole")
    ap.add_argument("--modes", default="full,cmp")
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--breakdown", action="store_true", help="per-stage ms/frame of one warm worker")
    ap.add_argument("--floor-only", action="store_true", help="only the physics-floor row")
    args = ap.parse_args()
    if args.breakdown:
        for mode in args.modes.split(","):
            print(json.dumps(breakdown(args.task, args.episodes, mode)), flush=True)
        return
    from randomization.cli import resolve_tasks
    from randomization.factory import GenerateConfig, generate
    task = resolve_tasks(args.task)
    if args.floor_only:
        print(json.dumps(physics_floor(task[0], args.episodes, args.modes.split(",")[0])), flush=True)
        return
    base = {}
    for mode in args.modes.split(","):
        for workers in (int(w) for w in args.workers.split(",")):
            out = Path(tempfile.mkdtemp(prefix="bench_factory_")) / "ds"
            cfg = GenerateConfig(tasks=task, episodes=args.episodes, out=str(out), seed=0, mode=mode,
                                 workers=workers, shard_size=max(1, args.episodes // 2),
                                 spec=FACTORY_SPEC)
            t0 = time.perf_counter()
            s = generate(cfg, progress=False)
            dt = time.perf_counter() - t0
            frames = max(s["frames"], 1)
            rec = {"name": f"factory/{mode}/workers{workers}", "frames_per_s": round(s["frames"] / dt, 2),
                   "episodes_per_hour": round(3600 * (s["episodes"] + s["failed"]) / dt, 1),
                   "episodes": s["episodes"], "failed": s["failed"], "frames": s["frames"], "seconds": round(dt, 1),
                   "bytes_per_frame": round(dir_bytes(out) / frames), "tactile_bytes_per_frame":
                   round(dir_bytes(out, "videos/observation.tactile.image") / frames),
                   "task": task[0], "machine": f"{platform.machine()} {os.cpu_count()} cpu"}
            base.setdefault(mode, rec["frames_per_s"])
            rec["speedup_vs_1_worker"] = round(rec["frames_per_s"] / base[mode], 2) if base[mode] else None
            print(json.dumps(rec), flush=True)
            shutil.rmtree(out.parent, ignore_errors=True)
    print(json.dumps(physics_floor(task[0], args.episodes, args.modes.split(",")[0])), flush=True)


# (stage, file the function is defined in, function name; "~" is cProfile's file for built-ins, which
# matches SAPIEN's and PyAV's C methods and not tacsim's Python wrappers of the same name, whose time
# would otherwise count twice).
STAGES = (
    ("physics (controller + PyBullet)", "tasks/base.py", "run_control_step"),
    ("pictures (SAPIEN render + read-back)", "~", "take_picture"),
    ("pictures (SAPIEN render + read-back)", "~", "get_picture"),
    ("optics (depth -> GelSight image + markers)", "optics_fast.py", "render_frame"),
    ("video encode", "dataset/video.py", "add"),
    ("pose mirror (sync_render)", "tacsim/world.py", "sync_render"),
)


def _matches(key, file: str, func: str) -> bool:
    f, _, name = key
    if file == "~":
        return f == "~" and (name.endswith(f".{func}>") or name.startswith(f"<method '{func}'"))
    return f.endswith(file) and name == func


def _expert_seconds(stats) -> float:
    """Time in the experts' act() as called by the episode loop (a subclass's act calling its base's
    counts once)."""
    return sum(ct for key, (*_, callers) in stats.items() if key[2] == "act"
               for caller, (_, _, _, ct) in callers.items() if caller[2] == "run_episode")


def breakdown(task_name: str, episodes: int, mode: str) -> dict:
    """Milliseconds per recorded frame by stage, one warm shard in this process (seed 0, factory DR)."""
    import cProfile
    import pstats
    from randomization.cli import resolve_tasks
    from randomization.factory import GenerateConfig, ShardPlan, run_shard
    task = resolve_tasks(task_name)[0]
    out = Path(tempfile.mkdtemp(prefix="bench_factory_")) / "ds"
    cfg = GenerateConfig(tasks=(task,), episodes=2 + 2 * episodes, out=str(out), seed=0, mode=mode,
                         spec=FACTORY_SPEC)
    warm = ShardPlan(0, task, 0, (0,), 0)
    run_shard(cfg.to_dict(), dataclasses.asdict(warm))
    plain = ShardPlan(1, task, 0, tuple(range(2, 2 + episodes)), 2)
    t0 = time.perf_counter()
    r_plain = run_shard(cfg.to_dict(), dataclasses.asdict(plain))
    fps_plain = r_plain["frames"] / (time.perf_counter() - t0)
    timed = ShardPlan(2, task, 0, tuple(range(2 + episodes, 2 + 2 * episodes)), 2 + episodes)
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    r = run_shard(cfg.to_dict(), dataclasses.asdict(timed))
    prof.disable()
    wall = time.perf_counter() - t0
    frames = max(r["frames"], 1)
    stats = pstats.Stats(prof).stats
    ms: dict[str, float] = {}
    for stage, file, func in STAGES:
        cum = sum(v[3] for key, v in stats.items() if _matches(key, file, func))
        ms[stage] = ms.get(stage, 0.0) + 1e3 * cum / frames
    ms["expert"] = 1e3 * _expert_seconds(stats) / frames
    ms["rest (observations, recording, writing, resets)"] = 1e3 * wall / frames - sum(ms.values())
    shutil.rmtree(out.parent, ignore_errors=True)
    return {"name": f"factory/breakdown/{mode}", "frames": r["frames"], "failed": r["failed"],
            "ms_per_frame": {k: round(v, 2) for k, v in ms.items()}, "profiled_frames_per_s": round(frames / wall, 2),
            "frames_per_s_without_profiler": round(fps_plain, 2), "task": task,
            "machine": f"{platform.machine()} {os.cpu_count()} cpu"}


def physics_floor(task: str, episodes: int, mode: str = "cmp") -> dict:
    """Frames per physics second of the factory's own episodes (seed 0, the rows' randomization, touch
    on), timed inside `run_control_step`; plus the frames/s of the whole in-process episode loop."""
    import tasks.env
    from randomization.factory import GenerateConfig, ShardPlan, make_env, run_episode
    from randomization.scene_dr import SceneRandomizer
    out = Path(tempfile.mkdtemp(prefix="bench_factory_")) / "ds"
    cfg = GenerateConfig(tasks=(task,), episodes=episodes, out=str(out), seed=0, mode=mode, spec=FACTORY_SPEC)
    physics_s = [0.0]
    control_step = tasks.env.run_control_step

    def timed_control_step(t):
        t0 = time.perf_counter()
        control_step(t)
        physics_s[0] += time.perf_counter() - t0

    tasks.env.run_control_step = timed_control_step  # the env's step looks the name up in tasks.env
    try:
        env = make_env(cfg, task)
        plan = ShardPlan(0, task, 0, tuple(range(episodes)), 0)
        randomizer = SceneRandomizer(env)
        run_episode(env, cfg, ShardPlan(0, task, 0, (episodes,), 0), episodes, randomizer)  # warm-up: renderer set-up
        frames, ok, physics_s[0] = 0, 0, 0.0
        t0 = time.perf_counter()
        for ep in plan.episodes:
            _, summary = run_episode(env, cfg, plan, ep, randomizer)
            frames += summary["steps"]
            ok += summary["success"]
        wall = time.perf_counter() - t0
        env.close()
    finally:
        tasks.env.run_control_step = control_step
        shutil.rmtree(out.parent, ignore_errors=True)
    return {"name": "factory/physics-floor", "frames_per_s": round(frames / physics_s[0], 2),
            "loop_frames_per_s": round(frames / wall, 2), "frames": frames, "successes": ok, "episodes": episodes,
            "physics_seconds": round(physics_s[0], 1), "seconds": round(wall, 1), "mode": mode, "task": task,
            "dr": list(FACTORY_SPEC.dr), "touch": True, "machine": f"{platform.machine()} {os.cpu_count()} cpu"}


if __name__ == "__main__":
    main()
