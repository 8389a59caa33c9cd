"""Benchmark: `tacsim eval` with 1 and 2 workers (episodes/hour, speed-up), and the records compared.

    .venv/bin/python bench/bench_eval.py [--task PegInHole] [--episodes 25] [--policy expert] [--workers 1,2]
    .venv/bin/python bench/bench_eval.py --policy POLICY.pt --workers 1 --cameras every,skip,every,skip \
        --episodes 2 --max-steps 100 --placement-scale 0.1

`--workers 1,2,1,2` alternates configurations (each speed-up is against the 1-worker run just before it),
which shows how much of a difference is the machine's load changing between runs. `--cameras`: `skip`
(the default: the evaluator renders the cameras only on the steps whose images the policy reads,
`image_history`) or `every` (every step, as before 2026-12-20); `speedup_vs_every` is against the last
`every` run, and the records must be equal. `--lost off,on,off,on` alternates `end_lost_part` (an episode whose
part is lost ends there, docs/evaluation.md): `speedup_vs_off` is against the last `off` run, the records of one
setting must be equal, and every episode's success the same across settings.

Each configuration evaluates into a fresh temporary folder and reports the wall time of the whole
`run_eval` call as a user sees it: worker spawn, imports and each process's renderer start-up
(SAPIEN's BRDF table on lavapipe, 7-12 s) included. `warm_episodes_per_hour` divides by the sum of
the episodes' own wall times instead (what a long run approaches per worker). The load average
before and after each configuration is printed with it: on a shared machine the speed-up is only
as good as the cores the other jobs leave free. The last line checks that every configuration wrote
the same records (wall times aside).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def every_step():
    """The --policy of this benchmark without its image_history: the evaluator renders every step."""
    from policy.eval.policies import load_policy
    p = load_policy(os.environ["BENCH_EVAL_POLICY"])
    if hasattr(p, "image_history"):
        p.image_history = None
    return p


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="PegInHole")
    ap.add_argument("--episodes", type=int, default=25)
    ap.add_argument("--policy", default="expert")
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--max-steps", type=int, default=None)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--cameras", default="skip", help="comma list of skip / every (see the module docstring)")
    ap.add_argument("--placement-scale", type=float, default=1.0)
    ap.add_argument("--lost", default="off", help="comma list of off / on: eval end_lost_part (module docstring)")
    args = ap.parse_args()
    os.environ["BENCH_EVAL_POLICY"] = args.policy
    from policy.eval import EvalConfig, run_eval
    from policy.eval.records import read_records
    results, records = {}, {}  # wall by worker count (the latest run of each); records by (workers, cameras)
    every_wall = off_wall = None
    successes = {}
    for w, cams, lost in ((int(x), c, lo) for x in args.workers.split(",") for c in args.cameras.split(",")
                          for lo in args.lost.split(",")):
        if cams not in ("skip", "every"):
            raise SystemExit(f"--cameras {cams!r}: use skip or every")
        if lost not in ("off", "on"):
            raise SystemExit(f"--lost {lost!r}: use off or on")
        tmp = Path(tempfile.mkdtemp(prefix="bench_eval_"))
        spec = args.policy if cams == "skip" else "bench.bench_eval:every_step"
        cfg = EvalConfig(policy=spec, tasks=(args.task,), episodes=args.episodes, out=str(tmp / "ev"),
                         seed=args.seed, workers=w, max_steps=args.max_steps, placement_scale=args.placement_scale,
                         end_lost_part=lost == "on")
        before = load()
        t0 = time.perf_counter()
        summary = run_eval(cfg, progress=False)
        wall = time.perf_counter() - t0
        recs = read_records(tmp / "ev" / "episodes.jsonl")
        ep_wall = sum(r["wall_s"] for r in recs)
        steps = sum(r["steps"] for r in recs)
        results[w] = wall
        every_wall = wall if cams == "every" else every_wall
        off_wall = wall if lost == "off" else off_wall
        successes[(w, cams, lost)] = [bool(r["success"]) for r in sorted(recs, key=lambda r: r["episode"])]
        records[(w, cams, lost)] = sorted(({k: v for k, v in r.items() if k not in ("wall_s", "policy")} for r in recs),
                                    key=lambda r: r["episode"])
        print(json.dumps({
            "name": f"eval/{args.policy}/{summary['policy']}", "task": summary["identity"]["tasks"][0], "workers": w,
            "episodes": len(recs), "wall_s": round(wall, 1), "episodes_per_hour": round(3600 * len(recs) / wall, 1),
            "warm_episodes_per_hour_per_worker": round(3600 * len(recs) / ep_wall, 1),
            "control_steps_per_s": round(steps / wall, 1),
            # What is not spent inside episodes (spawn, imports, env builds, renderer start-up, idle tail):
            # the wall time minus the episodes' own time shared among the workers.
            "overhead_s": round(wall - ep_wall / w, 1), "mean_episode_s": round(ep_wall / len(recs), 2), "speedup_vs_1": round(results[1] / wall, 2) if 1 in results else None,
            "cameras": cams, "speedup_vs_every": round(every_wall / wall, 2) if every_wall else None,
            "end_lost_part": lost, "control_steps": steps,
            "speedup_vs_off": round(off_wall / wall, 2) if off_wall and lost == "on" else None,
            "success": summary["tasks"][summary["identity"]["tasks"][0]]["success"]["rate"],
            "load_before": before, "load_after": load(),
            "machine": f"{platform.machine()} {os.cpu_count()} cpu", "date": time.strftime("%Y-%m-%d %H:%M"),
        }), flush=True)
        shutil.rmtree(tmp, ignore_errors=True)
    for lost in sorted({k[2] for k in records}):
        ws = [k for k in records if k[2] == lost]
        print(json.dumps({"name": "eval/records-equal", "configurations": ws,
                          "equal": all(records[w] == records[ws[0]] for w in ws)}), flush=True)
    ks = list(successes)
    print(json.dumps({"name": "eval/successes-equal", "configurations": ks,
                      "equal": all(successes[k] == successes[ks[0]] for k in ks)}), flush=True)


if __name__ == "__main__":
    main()
