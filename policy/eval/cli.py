"""`tacsim eval`: run a policy in closed loop on tasks under a suite; records, summary, table."""

from __future__ import annotations


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "eval", help="closed-loop evaluation of a policy (checkpoint, expert or random) with Wilson intervals",
        description="Run N episodes per task with a policy in the loop, write DIR/episodes.jsonl (one record per "
                    "episode), DIR/summary.json and DIR/summary.md, print a table and, as the last line, one JSON "
                    "object. Re-running the same command resumes; a different command on the same folder is refused.")
    p.add_argument("--policy", required=True, help="POLICY.pt (a checkpoint), expert or random")
    p.add_argument("--task", required=True, help="task id or short name (PegInHole), a comma list, or all")
    p.add_argument("--episodes", type=int, required=True, help="episodes per task (paper: 25 lightbulb/plug, 15 others)")
    p.add_argument("--seed", type=int, default=1000, help="evaluation seed: episode e of task t draws from (seed, t, e)")
    p.add_argument("--suite", default="nominal",
                   help="nominal, grasp, target, height+, height-, tactile-noise, camera-occlusion, or a suite YAML path")
    p.add_argument("--workers", type=int, default=1, help="worker processes (each pays the renderer's 7-12 s start-up)")
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--execute", type=int, default=None, help="actions executed per chunk (default: the policy's n_action_steps)")
    p.add_argument("--execute-contact", type=int, default=None,
                   help="while the held part presses on the world, re-plan after at most this many actions "
                        "(default: none, every chunk runs --execute)")
    p.add_argument("--ensemble", type=float, default=None, metavar="M",
                   help="ACT-style temporal ensembling: query every step and execute the mean of the overlapping "
                        "chunks' targets, weighted exp(-M i) from the oldest (0: plain mean; ACT uses 0.01) "
                        "(default: none, chunks run open loop)")
    p.add_argument("--end-lost-part", action="store_true",
                   help="end an episode as dropped_part once the gel has been off the held part for the task's "
                        "lost_part_steps (20; the lightbulb, which regrasps, 140) instead of at the step limit")
    p.add_argument("--video-episodes", type=int, default=0, help="write MP4s of the first V episodes of each task")
    p.add_argument("--max-steps", type=int, default=None, help="cap on control steps per episode (default: the task's evaluation limit, twice its expert's p95 length; docs/tasks.md)")
    p.add_argument("--placement-scale", type=float, default=1.0,
                   help="spread of the tasks' initial placements relative to their own ranges, in [0, 1]; use the "
                        "value the policy's demonstrations were generated with")
    p.add_argument("--sensor", default=None, metavar="YAML",
                   help="a sensor YAML the envs run; a touch-reading checkpoint must have been trained on its "
                        "model (default: the shipped GelSight Mini, tacsim/gelsight/configs/gelsight_mini.yaml)")
    p.add_argument("--out", required=True, help="output folder (new, empty, or this command's earlier folder)")
    p.add_argument("--quiet", action="store_true", help="no progress bar (as train and experiment run)")
    p.add_argument("--no-progress", action="store_true", help="the older spelling of --quiet (deprecated)")
    p.set_defaults(func=_run)


def _run(args) -> int:
    import json

    import sys

    from policy.eval import EvalConfig, run_eval
    from policy.eval.summary import format_markdown
    if args.no_progress:
        print("tacsim eval: note: --no-progress is deprecated; use --quiet (as train and experiment run do)",
              file=sys.stderr)
    tasks = ("all",) if args.task == "all" else tuple(t.strip() for t in args.task.split(",") if t.strip())
    cfg = EvalConfig(policy=args.policy, tasks=tasks, episodes=args.episodes, out=args.out, seed=args.seed,
                     suite=args.suite, workers=args.workers, backend=args.backend, execute=args.execute, execute_contact=args.execute_contact, ensemble=args.ensemble,
                     end_lost_part=args.end_lost_part,
                     video_episodes=args.video_episodes, max_steps=args.max_steps,
                     placement_scale=args.placement_scale, sensor=args.sensor)
    summary = run_eval(cfg, progress=not (args.quiet or args.no_progress))
    print(format_markdown(summary))
    short = {"out": args.out, "policy": summary["policy"], "suite": summary["suite"], "seed": summary["seed"],
             "episodes": summary["episodes"], "new_episodes": summary["new_episodes"], "seconds": summary["seconds"],
             "average": summary["average"],
             "columns": {k: v["rate"] for k, v in summary["columns"].items()},
             "tasks": {t: {"success": e["success"]["rate"], **({"alignment": e["alignment"]["rate"]} if "alignment" in e else {})}
                       for t, e in summary["tasks"].items()}}
    print(json.dumps(short))
    return 0
