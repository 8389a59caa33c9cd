"""Benchmark: the touch record's bytes per frame and what it costs the factory (issue 32, requirement 1).

    .venv/bin/python bench/bench_touch_record.py [--tasks PegInHole,PlugInsertion] [--episodes 2]
                                                 [--mode cmp] [--rounds 3]

Runs the factory's own episode loop (`factory.run_episode`: default sizes, the shipped sensor, no
randomization, failed episodes kept) for a few expert episodes per task, then writes the same shard
with and without the touch record, in alternation, `--rounds` times each. Prints one JSON line per
task: the record's bytes per frame (all frames, in contact, free) beside the touch video's and the
whole shard's, the writer's extra milliseconds per frame (median of the rounds) and the episode
loop's (encoding each frame's record), on one core.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bench._common import pin_one_core  # noqa: E402

pin_one_core()

from randomization import factory  # noqa: E402
from randomization.dataset import layout  # noqa: E402
from randomization.dataset import touch_record as tr  # noqa: E402
from randomization.dataset.writer import write_shard  # noqa: E402
from randomization.factory import GenerateConfig  # noqa: E402


def folder_bytes(root: Path, sub: str) -> int:
    return sum(p.stat().st_size for p in (root / sub).rglob("*") if p.is_file())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", default="PegInHole,PlugInsertion")
    ap.add_argument("--episodes", type=int, default=2)
    ap.add_argument("--mode", default="cmp", choices=factory.MODES)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    from randomization.cli import resolve_tasks
    work = Path(tempfile.mkdtemp(prefix="tacsim-touch-record-"))
    try:
        for task in resolve_tasks(args.tasks):
            cfg = GenerateConfig(tasks=(task,), episodes=args.episodes, out=str(work / "unused"), mode=args.mode,
                                 keep_failures=True, shard_size=args.episodes)
            plan = factory.plan_shards(cfg)[0]
            env = factory.make_env(cfg, task)
            try:
                t0 = time.perf_counter()
                records = [factory.run_episode(env, cfg, plan, ep)[0] for ep in plan.episodes]
                loop_s = time.perf_counter() - t0
                feats = factory.features_for(cfg, env)
                fps = env.config.control_hz
            finally:
                env.close()
            frames = sum(r.length for r in records)
            bare = [dataclasses.replace(r, touch=None) for r in records]
            times = {"with": [], "without": []}
            for rnd in range(args.rounds):
                for name, recs in (("with", records), ("without", bare)):
                    root = work / f"{name}-{rnd}"
                    t0 = time.perf_counter()
                    write_shard(root, 0, recs, feats, fps, {})
                    times[name].append(time.perf_counter() - t0)
            root = work / "with-0"
            rel = layout.record_path(0)
            rows = tr.read_records(root / rel)
            t0 = time.perf_counter()
            for r in rows:
                tr.encode(r)
            encode_ms = (time.perf_counter() - t0) / len(rows) * 1e3
            touching = [r.indentation_mm is not None and bool(r.indentation_mm.any()) for r in rows]
            # Bytes of the contact and free frames: each kind written alone.
            sizes = {}
            for kind, keep in (("contact", True), ("free", False)):
                sel = [[r for r, t in zip(rows, touching) if t == keep]]
                if sel[0]:
                    tr.write_record(tr.record_table(sel), work / f"{kind}.parquet")
                    sizes[kind] = round(os.path.getsize(work / f"{kind}.parquet") / len(sel[0]), 1)
            touch_video = root / layout.video_path(layout.TACTILE_VIDEO_KEY, 0)
            print(json.dumps({
                "name": f"touch_record/{args.mode}/{task}", "episodes": len(records), "frames": frames,
                "frames_in_contact": int(sum(touching)), "tactile_size": list(feats[-1].shape[:2]),
                "render_size": next((list(r.indentation_mm.shape) for r in rows if r.indentation_mm is not None), None),
                "record_bytes_per_frame": round(os.path.getsize(root / rel) / frames, 1),
                "record_bytes_per_frame_by_kind": sizes,
                "touch_video_bytes_per_frame": round(touch_video.stat().st_size / frames, 1),
                "shard_bytes_per_frame_without_record": round(sum(folder_bytes(work / "without-0", s)
                                                                  for s in ("data", "videos", "meta")) / frames, 1),
                "writer_ms_per_frame_with": round(statistics.median(times["with"]) / frames * 1e3, 3),
                "writer_ms_per_frame_without": round(statistics.median(times["without"]) / frames * 1e3, 3),
                "writer_extra_ms_per_frame": round((statistics.median(times["with"]) - statistics.median(times["without"]))
                                                   / frames * 1e3, 3),
                "loop_encode_ms_per_frame": round(encode_ms, 3),
                "episode_loop_ms_per_frame": round(loop_s / frames * 1e3, 1),
                "rounds": args.rounds, "cores_used": 1}), flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
