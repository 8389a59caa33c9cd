"""`tacsim rollout`: run a task's scripted expert (or random actions) for N episodes.

The verb lives in the CLI layer, not in `tasks`: with --perturb/--dr/--spec it draws episodes as the
factory does (randomization), which sits above tasks. The episodes themselves are `tasks.rollout`'s.
"""

from __future__ import annotations

import argparse

from tacsim.view_cameras import DEFAULT_CAMERA_SIZE


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "rollout", help="run episodes of a task (scripted expert or random actions)",
        description="Run episodes of a task with its scripted expert (--expert) or uniform random actions, "
                    "print a summary table and, as the last line, one JSON object.")
    p.add_argument("--task", required=True, help="task id or short name, e.g. PegInHole or tacsim/PegInHole-v0")
    p.add_argument("--expert", action="store_true", help="use the scripted expert (default: random actions)")
    p.add_argument("--episodes", type=int, default=1)
    p.add_argument("--seed", type=int, default=0, help="first episode seed (episode i uses seed + i)")
    p.add_argument("--video", default=None, help="write an MP4: three cameras, tactile image, phase/force overlay")
    p.add_argument("--camera-size", type=int, default=DEFAULT_CAMERA_SIZE,
                   help="RGB camera size in pixels (square; generate's default too)")
    p.add_argument("--tactile-scale", type=float, default=1.0, help="tactile image size relative to 240x320")
    p.add_argument("--cameras", action=argparse.BooleanOptionalAction, default=None,
                   help="render the RGB cameras (default: only when --video is given)")
    p.add_argument("--max-steps", type=int, default=None, help="cap on control steps per episode")
    p.add_argument("--perturb", default="", help="comma list of grasp,target,height, drawn as `generate` draws them")
    p.add_argument("--dr", default="", help="comma list of visual,physics,tactile")
    p.add_argument("--spec", default=None, help="a randomization preset or YAML, as for generate")
    p.add_argument("--placement-scale", type=float, default=1.0,
                   help="spread of the initial placements (target pose, hand start) relative to the task's ranges, "
                        "in [0, 1] (default 1)")
    p.set_defaults(func=_run)


def _factory_draws(args, env_id: str):
    """With --perturb/--dr/--spec, episode i is `tacsim generate --seed S`'s draw i of this task: the same
    randomization applied the same way, reset with the draw's own seed."""
    from randomization.episode_env import apply_draw
    from randomization.sampling import draw_episode
    from randomization.scene_dr import SceneRandomizer
    from randomization.specs import DR_GROUPS, PERTURBATIONS, RandomizationSpec, load_spec, parse_groups
    spec = load_spec(args.spec) if args.spec else RandomizationSpec()
    spec = spec.replace(perturb=parse_groups(args.perturb, PERTURBATIONS, "perturbation") or spec.perturb,
                        dr=parse_groups(args.dr, DR_GROUPS, "randomization group") or spec.dr)
    randomizers = {}

    def prepare(env, ep):
        draw = draw_episode(spec, args.seed, env_id, ep)
        r = randomizers.setdefault(id(env), SceneRandomizer(env))
        options, applied = apply_draw(env, draw, r)
        return draw.env_seed, options, {"draw": draw.values, "applied": applied}

    return prepare, spec


def _run(args) -> int:
    import json

    from randomization.episode_env import env_spec
    from tasks.base import resolve_task
    from tasks.rollout import RolloutConfig, format_table, run_rollouts
    cfg = RolloutConfig(task=args.task, episodes=args.episodes, seed=args.seed, expert=args.expert, video=args.video,
                        camera_size=args.camera_size, tactile_scale=args.tactile_scale, cameras=args.cameras,
                        max_steps=args.max_steps)
    env_id = resolve_task(args.task)
    prepare, dr = None, ()
    if args.perturb or args.dr or args.spec:
        prepare, spec = _factory_draws(args, env_id)
        dr = spec.dr
        print(f"randomization: perturb {', '.join(spec.perturb) or 'none'}; dr {', '.join(spec.dr) or 'none'} "
              f"(episode i = generate --seed {args.seed}'s draw i)", flush=True)
    # The env as the factory builds it (the episode seam: clearance levels under physics DR, the placement
    # scale, which the task checks before a world is made); cameras only when asked for or filmed.
    env = env_spec(env_id, dr, args.placement_scale, camera_size=cfg.camera_size, cameras=cfg.renders_cameras,
                   tactile_scale=cfg.tactile_scale)
    summary = run_rollouts(cfg, prepare=prepare, task_kwargs=env.task_kwargs, env_config=env.config,
                           progress=lambda r: print(f"seed {r.seed}: success={r.success} steps={r.steps} "
                                                    f"({r.seconds:.1f} s)"
                                                    + (f" applied {', '.join(r.detail['applied'])}" if r.detail else ""),
                                                    flush=True))
    print(format_table(summary))
    print(json.dumps({k: v for k, v in summary.items() if k != "episodes_detail"}))
    return 0
