"""Seconds a frozen-prefix training step takes with 2 threads alone, 1 thread alone, and two 1-thread trainings side
by side: whether `experiment run` should pair trainings on two cores (experiments.lanes; BENCHMARKS.md "Trainings
side by side").

Reads an experiment run folder's demonstrations, shared encoder and each method's policy stage (its exact model
config), and trains on one task's episodes so the prefix cache builds in seconds. One JSON line per training.

    python bench/bench_train_threads.py RUN_DIR [--methods vla dp] [--steps 400] [--task tacsim/PegInHole-v0]
"""

from __future__ import annotations

import argparse
import glob
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def one(run: str, method: str, threads: int, steps: int, task: str, out: str) -> dict:
    from policy.family import config as PC
    from policy.family.trainer import resolve_train_config, train_policy

    st = Path(run) / "stages"
    rec = json.loads(Path(glob.glob(str(st / "policy" / f"{method}-s0-*" / "stage.json"))[0]).read_text())
    t = PC.replace(resolve_train_config("cpu", steps, 0), num_threads=threads, log_every=50, eval_every=10**6,
                   save_every=10**6)
    t0 = time.perf_counter()
    m = train_policy(glob.glob(str(st / "demos" / "*" / "data"))[0], out, method, "cpu",
                     encoder=glob.glob(str(st / "encoder" / "*" / "policy.pt"))[0], steps=steps, seed=0, task=task,
                     fresh=True, progress=False, train_cfg=t, model_cfg=PC.from_dict(PC.PolicyConfig, rec["inputs"]["model"]))
    rows = [json.loads(line) for line in open(out + ".metrics.jsonl")]
    sps = [r["seconds_per_step"] for r in rows if r.get("event") == "train"]
    return {"method": method, "threads": threads, "steps": steps, "s_per_step": round(sps[-1], 4),
            "wall_s": round(time.perf_counter() - t0, 1), "prefix_cache_s": m.get("prefix_cache_seconds")}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", help="an experiment run folder (tacsim experiment run --out) with seed 0's policies")
    p.add_argument("--methods", nargs="+", default=["vla", "dp"])
    p.add_argument("--steps", type=int, default=400)
    p.add_argument("--task", default="tacsim/PegInHole-v0")
    p.add_argument("--one", nargs=3, metavar=("METHOD", "THREADS", "OUT"), help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.one:
        print(json.dumps(one(a.run, a.one[0], int(a.one[1]), a.steps, a.task, a.one[2])), flush=True)
        return
    tmp = Path(tempfile.mkdtemp(prefix="threads-"))

    def start(method, threads, name):
        return subprocess.Popen([sys.executable, __file__, a.run, "--steps", str(a.steps), "--task", a.task, "--one",
                                 method, str(threads), str(tmp / f"{name}.pt")])

    for m in a.methods:
        for threads, name in ((2, f"{m}-t2"), (1, f"{m}-t1")):
            start(m, threads, name).wait()
        pair = [start(m, 1, f"{m}-pair{i}") for i in (0, 1)]  # side by side
        for q in pair:
            q.wait()


if __name__ == "__main__":
    main()
