"""The figures RESULTS.md quotes beside an experiment's generated write-ups, from its stored records.

    python bench/cpu_run_details.py episodes RESULTS_DIR [--seeds 1,2]   # failures; PegInHole episodes; p-values
    python bench/cpu_run_details.py seeds RESULTS_DIR      # Table I's counts per training seed
    python bench/cpu_run_details.py times DIR [--seed S]   # wall time by stage kind, from the stage records
    python bench/cpu_run_details.py gate POLICY.pt         # a gated policy's g_t over its standardised input

`episodes` reads the nominal evaluations of an exported (or run) experiment folder (Table I's six methods unless
--methods says otherwise, every seed the folder holds unless --seeds names some): how the episodes of each task
ended, and how many successes had no gel force left at the success step (let go before it), per method; the
steps the evaluations ran per seed, and how many of them in contact (gel force); per PegInHole episode and seed
its first interaction step, its length (the success step where it succeeded), its first step with no gel force
(the part let go) and its median wrist force over the last 50 steps; and the unadjusted Fisher p-values, seeds
pooled, of the PegInHole comparisons RESULTS.md names. `seeds` is Table I cell by cell per seed (the write-ups
pool them). `gate` runs the checkpoint's own gate (policy.family.tactile_tokens.ResTacToken.gate) on the log-variance
at -3..+3 standard deviations of its training frames', the range its input spans. `times` sums the finished
stages' recorded seconds by kind, of one seed's plan with --seed (an export keeps the first record of a stage
that several seeds share, so a later seed's shared stages are timed in its own run folder). The stages are found
as the report finds them (experiments.plan.Planner)."""

from __future__ import annotations

import argparse
import collections
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from experiments import plan as P  # noqa: E402
from experiments.paper import TABLE1  # noqa: E402
from experiments.report import episode_records, table_data  # noqa: E402
from experiments.runner import folder_state, folder_versions, requested  # noqa: E402
from experiments.stages import StageStore  # noqa: E402


def _folder(path: str):
    """(store, planner, Table I's seeds) of an experiment folder, read as `tacsim experiment report` reads it."""
    root, marker, cfg = folder_state(path)
    return StageStore(root), P.Planner(cfg, folder_versions(marker)), P.seed_list(requested(marker).get("table1", ()))


def _evals(path: str, methods, task: str | None = None, only_seeds=None):
    """(method, training seed, records sorted by episode) per finished nominal evaluation of the methods (of
    only_seeds' training seeds where given)."""
    store, planner, seeds = _folder(path)
    for m in methods:
        for s in [s for s in seeds if only_seeds is None or s in only_seeds]:
            for t in ([task] if task else planner.cfg.tasks):
                recs = episode_records(store, planner.evaluation(m, s, t, "nominal"))
                if recs:
                    yield m, s, sorted(recs, key=lambda r: r["episode"])


def episodes(args) -> None:
    from experiments.stats import fisher_exact
    methods = args.methods.split(",")
    only = {int(x) for x in args.seeds.split(",")} if args.seeds else None
    ends = collections.defaultdict(collections.Counter)
    # A success whose gel reads no force at the success step was let go before it (the part fell the rest of the
    # way); the task's success test counts it, so this says how much of each count rests on such drops.
    held = collections.defaultdict(lambda: [0, 0])           # (task, method) -> [held at success, successes]
    work = collections.defaultdict(lambda: [0, 0])           # seed -> [steps, steps with gel force]
    for method, seed, recs in _evals(args.dir, methods, only_seeds=only):
        for r in recs:
            task = r["task"].split("/")[-1]
            ends[task][r["failure"] or "success"] += 1
            if r["success"]:
                held[task, method][0] += r["gel_force_per_step"][r["steps"]] > 0
                held[task, method][1] += 1
            work[seed][0] += r["steps"]
            work[seed][1] += sum(x > 0 for x in r["gel_force_per_step"])
    for task, c in sorted(ends.items()):
        print(f"{task}: " + ", ".join(f"{k} {v}" for k, v in c.most_common()))
    for task in sorted({t for t, _ in held}):
        got = {m: held[task, m] for m in methods if (task, m) in held}
        print(f"{task} successes with no gel force at the success step: "
              f"{sum(n - h for h, n in got.values())} of {sum(n for _, n in got.values())}; held per method: "
              + ", ".join(f"{m} {h}/{n}" for m, (h, n) in got.items()))
    print("evaluation steps per seed (all, with gel force): "
          + ", ".join(f"seed {s} {a}, {c}" for s, (a, c) in sorted(work.items())))
    peg = collections.defaultdict(list)
    for method, seed, recs in _evals(args.dir, methods, "tacsim/PegInHole-v0", only):
        peg[method] += recs
        print(f"\nPegInHole, {method} seed {seed}: episode success aligned failure steps interaction-step "
              "first-no-gel-force median-F/T-force-last-50-steps-N")
        for r in recs:
            g = r["gel_force_per_step"]
            print(f"  {r['episode']} {r['success']} {r['aligned']} {r['failure']} {r['steps']} "
                  f"{r['phases_reached'].get('interaction')} {next((i for i, x in enumerate(g) if x == 0), None)} "
                  f"{float(np.median(r['ft_force_per_step'][-50:])):.1f}")
    done = {m: sum(r["success"] for r in recs) for m, recs in peg.items()}
    n = {m: len(recs) for m, recs in peg.items()}
    print("\nPeg-I, Fisher exact against vla (unadjusted; seeds pooled):")
    for m in ("vla-tunit", "vla-tresnet", "restacvla"):
        if m in done and "vla" in done:
            print(f"  {m} {done[m]}/{n[m]} vs vla {done['vla']}/{n['vla']}: p = "
                  f"{fisher_exact(done[m], n[m], done['vla'], n['vla']):.3f}")
    touch = [m for m in ("vla-tunit", "vla-tresnet", "restacvla") if m in done]
    if touch and "vla" in done:
        k, nn = sum(done[m] for m in touch), sum(n[m] for m in touch)
        print(f"  pooled {'+'.join(touch)} {k}/{nn} vs vla {done['vla']}/{n['vla']}: p = "
              f"{fisher_exact(k, nn, done['vla'], n['vla']):.3f}")


def seeds(args) -> None:
    """Each Table I cell as its count per training seed (the write-ups pool the seeds), and the average per seed."""
    store, planner, all_seeds = _folder(args.dir)
    per_seed = {s: table_data(store, planner, TABLE1, (s,)) for s in all_seeds}   # a cell: [] or [0/1 array]
    names = [c.name for c in TABLE1.cells]
    print(f"Table I per seed ({', '.join(map(str, all_seeds))}): successes/episodes; Avg per seed in %")
    print("| Method | " + " | ".join(names) + " | Avg per seed |")
    print("|---" * (len(names) + 2) + "|")
    for m in TABLE1.methods:
        got = {s: {c: per_seed[s][m]["cells"][c] for c in names} for s in all_seeds}
        cells = [", ".join(f"{got[s][c][0].sum()}/{got[s][c][0].size}" if got[s][c] else "-" for s in all_seeds)
                 for c in names]
        avg = [f"{100 * np.mean([got[s][c][0].mean() for c in names]):.1f}" if all(got[s].values()) else "-"
               for s in all_seeds]
        print(f"| `{m}` | " + " | ".join(cells) + " | " + ", ".join(avg) + " |")


def times(args) -> None:
    """Stage count and wall time by stage kind over the folder's planned stages (`all`'s, of --seed or of every
    seed it holds)."""
    root, marker, cfg = folder_state(args.dir)
    store = StageStore(root)
    seeds = (args.seed,) if args.seed is not None else P.seed_list(requested(marker).get("table1", ()))
    stages = {st.key: st for st in P.plan("all", cfg, seeds, folder_versions(marker))}.values()
    count, seconds = collections.Counter(), collections.Counter()
    for st in stages:
        rec = store.record(st)
        if rec is not None:
            count[st.kind] += 1
            seconds[st.kind] += rec["seconds"]
    for kind in count:
        print(f"{kind}: {count[kind]} stages, {seconds[kind] / 60:.1f} min")
    total = sum(seconds.values())
    print(f"all: {sum(count.values())} stages, {total:.0f} s = {total / 3600:.2f} h")


def gate(args) -> None:
    import torch
    from policy.eval.policies import load_policy
    token = load_policy(args.ckpt).model.tactile
    if not getattr(token, "gated", False):
        raise SystemExit(f"{args.ckpt} has no surprise-aware gate (method without one, or gate = 1)")
    s = torch.arange(-3.0, 3.5, 1.0)
    with torch.no_grad():
        g = token.gate(token.logvar_mean + s * token.logvar_std)
    print(json.dumps({"ckpt": args.ckpt, "std_from_mean": s.tolist(), "gate": [round(float(x), 3) for x in g]}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(required=True)
    e = sub.add_parser("episodes")
    e.add_argument("dir", help="an experiment folder (tacsim experiment run --out, or export --into)")
    e.add_argument("--methods", default=",".join(TABLE1.methods), help="comma-separated policies (default: Table I's six)")
    e.add_argument("--seeds", default=None, help="comma-separated training seeds to read (e.g. 1,2; "
                   "default: all the folder's), to test a comparison on seeds that did not suggest it")
    e.set_defaults(func=episodes)
    t = sub.add_parser("seeds")
    t.add_argument("dir", help="an experiment folder (tacsim experiment run --out, or export --into)")
    t.set_defaults(func=seeds)
    w = sub.add_parser("times")
    w.add_argument("dir", help="an experiment folder (tacsim experiment run --out, or export --into)")
    w.add_argument("--seed", type=int, default=None, help="one training seed's stages (default: all the folder's)")
    w.set_defaults(func=times)
    g = sub.add_parser("gate")
    g.add_argument("ckpt", help="a restacvla policy checkpoint (its experiment's stages/policy/*/policy.pt)")
    g.set_defaults(func=gate)
    args = ap.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
