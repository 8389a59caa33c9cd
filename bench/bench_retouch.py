"""Benchmark: `tacsim dataset retouch` against `tacsim generate --mode cmp` for the same corpus, with the
physics-only floor beside both, in one run on one core (issue 32, requirement 5).

    .venv/bin/python bench/bench_retouch.py [--task PegInHole] [--episodes 4] [--variants 2]

1. `tacsim generate --mode cmp` of N episodes (default sizes, visual + physics + tactile
   randomization, one worker), timed as a user sees it (process start-up and the renderer's set-up
   included);
2. `tacsim dataset retouch` of that corpus with its own sensor and draws (which reproduces it), and
   with `--dr tactile --variants K` (new draws, K copies of each episode), timed the same way;
3. the physics floor (bench_factory.physics_floor): the same episodes replayed in this process,
   frames per second of physics alone, the rate any simulation is bounded by.
Each prints one JSON line; the retouch lines carry `x_generate`, their frames/s over generate's.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from bench._common import pin_one_core  # noqa: E402

pin_one_core()  # the child processes inherit the one core and the single-threaded maths


def _run(args: list[str]) -> tuple[float, dict]:
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "tacsim.cli.main", *args], cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"tacsim {' '.join(args)} failed ({p.returncode}): {p.stderr[-2000:]}")
    return wall, json.loads(p.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="PegInHole")
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--variants", type=int, default=2)
    args = ap.parse_args()
    machine = f"{platform.machine()} {os.cpu_count()} cpu"
    work = Path(tempfile.mkdtemp(prefix="bench_retouch_"))
    try:
        src = work / "generated"
        wall, out = _run(["generate", "--task", args.task, "--episodes", str(args.episodes), "--mode", "cmp",
                          "--dr", "visual,physics,tactile", "--seed", "0", "--out", str(src)])
        gen_fps = out["frames"] / wall
        print(json.dumps({"name": "retouch/generate-cmp", "frames": out["frames"], "episodes": out["episodes"],
                          "seconds": round(wall, 1), "frames_per_s": round(gen_fps, 2), "cores_used": 1,
                          "machine": machine}), flush=True)
        for name, extra in (("retouch/same-sensor", []),
                            (f"retouch/dr-tactile-variants{args.variants}",
                             ["--dr", "tactile", "--variants", str(args.variants)])):
            dst = work / name.replace("/", "-")
            wall, res = _run(["dataset", "retouch", str(src), "--out", str(dst), *extra])
            fps = res["frames"] / wall
            print(json.dumps({"name": name, "frames": res["frames"], "episodes": res["episodes"],
                              "seconds": round(wall, 1), "frames_per_s": round(fps, 2),
                              "x_generate": round(fps / gen_fps, 2), "cores_used": 1, "machine": machine}), flush=True)
        from bench.bench_factory import physics_floor
        from randomization.cli import resolve_tasks
        floor = physics_floor(resolve_tasks(args.task)[0], args.episodes, "cmp")
        print(json.dumps({**floor, "name": "retouch/physics-floor", "x_generate": round(floor["frames_per_s"] / gen_fps, 2),
                          "cores_used": 1}), flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
