"""Verbs of the experiments package: `tacsim experiment run|status|report`."""

from __future__ import annotations

import json


def register(sub) -> None:
    from experiments.config import PRESETS
    from experiments.plan import NAMES

    e = sub.add_parser("experiment", help="regenerate the paper's tables and figures in sim (cached, resumable stages)")
    esub = e.add_subparsers(dest="experiment_command", metavar="VERB", required=True)
    r = esub.add_parser("run", help="run (or resume) an experiment's stages, then write its tables and figures")
    r.add_argument("name", choices=NAMES, help="table1, table2, table3, fig-primitives, fig-gate or all")
    r.add_argument("--preset", choices=PRESETS, required=True,
                   help="experiments/configs/PRESET.yaml: smoke (tests), cpu (this 2-core machine), paper (GPU)")
    r.add_argument("--seeds", type=int, default=None, help="training seeds per method (default: the preset's)")
    r.add_argument("--first-seed", type=int, default=0,
                   help="the first training seed: --first-seed 1 --seeds 1 runs seed 1 only (another session's "
                        "or machine's share, gathered with `export`)")
    r.add_argument("--out", required=True, help="experiment folder (new, or one started with the same preset)")
    r.add_argument("--cores", type=int, default=None,
                   help="cores' worth of stages at once, e.g. two one-thread trainings side by side (default: "
                        "every core this process may use, or 1 where torch sees a GPU; 1: one stage at a time)")
    r.add_argument("--quiet", action="store_true", help="no progress bars inside stages")
    r.set_defaults(func=run_run)
    s = esub.add_parser("status", help="which stages are done, running and left, with time estimates")
    s.add_argument("dir")
    s.add_argument("--json", action="store_true", help="print the status as one JSON object")
    s.set_defaults(func=run_status)
    p = esub.add_parser("report", help="rebuild the write-ups (Markdown, CSV, JSON, PNG) from the finished stages")
    p.add_argument("dir")
    p.set_defaults(func=run_report)
    x = esub.add_parser("export", help="gather a run folder's results (records, summaries; no corpora or "
                                       "checkpoints) into a results folder and rebuild its write-ups there")
    x.add_argument("dir", help="a run folder (`tacsim experiment run --out`)")
    x.add_argument("--into", required=True, help="the results folder (new, or one exported into before with the "
                                                 "same preset), small enough to commit")
    x.set_defaults(func=run_export)


def run_run(args) -> int:
    import shlex
    import sys

    from experiments.lanes import default_cores
    from experiments.runner import run
    from experiments.stages import StageError

    try:
        command = " ".join(shlex.quote(a) for a in ["tacsim", "experiment", "run", args.name, "--preset", args.preset]
                           + (["--seeds", str(args.seeds)] if args.seeds is not None else [])
                           + (["--first-seed", str(args.first_seed)] if args.first_seed else []) + ["--out", args.out])
        res = run(args.name, args.preset, args.out, seeds=args.seeds, progress=not args.quiet, command=command,
                  first_seed=args.first_seed, cores=default_cores() if args.cores is None else args.cores)
    except StageError as exc:
        print(f"tacsim experiment run: error: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {', '.join(res['written'])} in {args.out}")
    print(json.dumps({k: v for k, v in res.items() if k != "written"}))
    return 0


def run_status(args) -> int:
    from experiments.runner import format_status, status

    s = status(args.dir)
    print(json.dumps(s) if args.json else format_status(s))
    return 0


def run_export(args) -> int:
    import sys

    from experiments.runner import ExperimentFolderError, export

    try:
        res = export(args.dir, args.into)
    except ExperimentFolderError as exc:
        print(f"tacsim experiment export: error: {exc}", file=sys.stderr)
        return 1
    seeds = "; ".join(f"{k} {', '.join(map(str, v))}" for k, v in res["seeds"].items())
    print(f"exported {res['copied']} stages from {args.dir} into {args.into} ({res['kept']} already there); "
          f"seeds now: {seeds}")
    print(f"wrote {', '.join(res['written'])} in {args.into}")
    return 0


def run_report(args) -> int:
    from experiments.runner import report

    written = report(args.dir)
    print(f"wrote {', '.join(written)} in {args.dir}")
    return 0
