"""Training steps per second with the prefix trained end to end and frozen on cached features (issue 30).

For `vla` and `dp` at a preset's size on a real corpus: the seconds per optimiser step of an end-to-end run
and of a run on the frozen prefix of an encoder (a `vla` trained end to end on the same corpus), one torch
thread each, alternating, plus the cost of building the cache and its size. One JSON line per run, then a
Markdown table of the ratios (BENCHMARKS.md "Frozen prefix"). The tactile methods get a 2-step tactile AE and
CMP trained on the corpus at setup: their weights do not change a step's cost.

    python bench/bench_frozen_prefix.py CORPUS [--preset cpu] [--steps 40] [--repeats 2] [--copies 1]
        [--methods vla dp ...|all] [--prefixes trained frozen]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _seconds_per_step(out: Path) -> float:
    rows = [json.loads(line) for line in Path(str(out) + ".metrics.jsonl").read_text().splitlines()]
    train = [r for r in rows if r.get("event") == "train"]
    return float(train[-1]["seconds_per_step"])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("corpus")
    p.add_argument("--preset", default="cpu")
    p.add_argument("--steps", type=int, default=40)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--copies", type=int, default=1, help="augmented copies of each frame in the cache")
    p.add_argument("--methods", nargs="+", default=["vla", "dp"], help="policy methods, or `all`")
    p.add_argument("--prefixes", nargs="+", default=["trained", "frozen"], choices=("trained", "frozen"),
                   help="end to end (trained), on the encoder's cached features (frozen), or both")
    args = p.parse_args()

    import torch

    from policy.family import config as PC
    from policy.family.trainer import train_policy
    from policy.pretrain import config as PT
    from policy.pretrain.trainer import train_cmp, train_tactile_ae

    methods = list(PC.METHODS) if args.methods == ["all"] else args.methods
    torch.set_num_threads(1)
    work = Path(tempfile.mkdtemp(prefix="bench-frozen-"))
    t = PC.replace(PC.train_preset(args.preset), steps=args.steps, eval_every=10 ** 9, save_every=args.steps,
                   log_every=args.steps, val_frames=8, num_threads=1, feature_copies=args.copies)
    enc = work / "encoder.pt"
    train_policy(args.corpus, enc, "vla", args.preset, train_cfg=PC.replace(t, steps=2, save_every=2, log_every=2),
                 progress=False)
    tiny = PT.train_preset(args.preset)
    tiny = PT.replace(tiny, steps=2, save_every=2, log_every=2, eval_every=10 ** 9, eval_frames=64, num_threads=1)
    needs = {PC.method_config(m, args.preset).tactile.kind for m in methods}
    ae = cmp = None
    if needs & {"tunit", "restac"}:
        ae = work / "tactile_ae.pt"
        train_tactile_ae(args.corpus, ae, PT.tactile_preset(args.preset), tiny, progress=False)
    if "restac" in needs:
        cmp = work / "cmp.pt"
        train_cmp(args.corpus, cmp, PT.cmp_preset(args.preset), tiny, tactile_ae=ae, progress=False)
    print(json.dumps({"name": "setup", "corpus": args.corpus, "preset": args.preset, "steps": args.steps,
                      "copies": args.copies, "load_1min": round(os.getloadavg()[0], 2), "threads": 1}), flush=True)
    times: dict = {}
    for r in range(args.repeats):
        for method in methods:
            for prefix in args.prefixes:
                out = work / f"{method}-{prefix}-{r}.pt"
                t0 = time.perf_counter()
                m = train_policy(args.corpus, out, method, args.preset, train_cfg=t, progress=False,
                                 encoder=enc if prefix == "frozen" else None, cmp=cmp, tactile_ae=ae)
                sps = _seconds_per_step(out)
                times.setdefault((method, prefix), []).append(sps)
                rows = [json.loads(x) for x in Path(str(out) + ".metrics.jsonl").read_text().splitlines()]
                cache = next((x for x in rows if x.get("event") == "prefix_cache"), {})
                print(json.dumps({"name": "run", "method": method, "prefix": prefix, "repeat": r,
                                  "seconds_per_step": round(sps, 4), "wall_s": round(time.perf_counter() - t0, 1),
                                  "cache_seconds": round(cache.get("seconds", 0.0), 1),
                                  "cache_mb": round(cache.get("bytes", 0) / 2 ** 20, 1), "params": m["params"],
                                  "load_1min": round(os.getloadavg()[0], 2)}), flush=True)
    def median(method, prefix):
        v = sorted(times.get((method, prefix), []))
        return v[len(v) // 2] if v else None

    print("\n| method | s/step end to end | s/step frozen prefix | speed-up |\n|---|---|---|---|")
    for method in methods:
        a, b = median(method, "trained"), median(method, "frozen")
        cell = lambda x: "-" if x is None else f"{x:.3f}"  # noqa: E731
        ratio = f"{a / b:.1f}x" if a and b else "-"
        print(f"| {method} | {cell(a)} | {cell(b)} | {ratio} |")


if __name__ == "__main__":
    main()
