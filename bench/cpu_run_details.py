"""The figures RESULTS.md quotes beside an experiment's generated write-ups, from its stored records.

    python bench/cpu_run_details.py episodes RESULTS_DIR [--seeds 1,2]   # failures; PegInHole episodes; p-values
    python bench/cpu_run_details.py seeds RESULTS_DIR      # Table I's counts per training seed
    python bench/cpu_run_details.py times DIR [--seed S]   # wall time by stage kind, from the stage records
    python bench/cpu_run_details.py gate POLICY.pt         # a gated policy's g_t over its standardised input
    python bench/cpu_run_details.py lost RUN_DIR           # what ending lost episodes would have saved
    python bench/cpu_run_details.py compare DIR_A DIR_B [--seed S]   # the same cells' evaluations in two runs

What each reading is: experiments/run_details.py (the logic lives there; this script parses the command
line and prints)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from experiments import run_details as D  # noqa: E402
from experiments.paper import TABLE1  # noqa: E402


def episodes(args) -> None:
    only = {int(x) for x in args.seeds.split(",")} if args.seeds else None
    print("\n".join(D.episode_endings(args.dir, args.methods.split(","), only)))


def seeds(args) -> None:
    print("\n".join(D.table1_per_seed(args.dir)))


def times(args) -> None:
    print("\n".join(D.stage_times(args.dir, args.seed)))


def lost(args) -> None:
    try:
        print("\n".join(D.lost_part_savings(args.dir)))
    except ValueError as exc:
        raise SystemExit(str(exc)) from None


def compare(args) -> None:
    print("\n".join(D.compare_runs(args.a, args.b, args.seed)))


def gate(args) -> None:
    try:
        print(json.dumps(D.gate_curve(args.ckpt)))
    except ValueError as exc:
        raise SystemExit(str(exc)) from None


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
    lo = sub.add_parser("lost")
    lo.add_argument("dir", help="an experiment run folder (tacsim experiment run --out; an export's series are thinned)")
    lo.set_defaults(func=lost)
    c = sub.add_parser("compare")
    c.add_argument("a", help="an experiment folder")
    c.add_argument("b", help="another experiment folder of the same cells (e.g. with eval.end_lost_part)")
    c.add_argument("--seed", type=int, default=None, help="one training seed's evaluations (default: each folder's)")
    c.set_defaults(func=compare)
    g = sub.add_parser("gate")
    g.add_argument("ckpt", help="a restacvla policy checkpoint (its experiment's stages/policy/*/policy.pt)")
    g.set_defaults(func=gate)
    args = ap.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
