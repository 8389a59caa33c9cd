"""Benchmark the tasks: expert success over N seeded episodes, and control steps per second.

    python bench/bench_tasks.py                       # both measurements, every task
    python bench/bench_tasks.py --only rates --episodes 50 --tasks PegInHole
    python bench/bench_tasks.py --only speed --steps 30
    python bench/bench_tasks.py --only rates --perturb grasp --tasks PlugInsertion --episodes 20

``--perturb grasp|target|height`` draws each episode's perturbation with the data factory's sampler
(``randomization.sampling.draw_episode`` on the ``paper-<name>`` preset, global seed ``--seed``,
episode index 0..N-1) and resets with its ``env_seed`` and ``options={"randomization": values}``,
as ``randomization.factory.run_episode`` does.

Expert rates run with touch on (the GelSight sensor, whose soft gel contact is part of the grasp
physics) and the RGB cameras off (the experts use privileged state and the wrist force, not
images); ``--no-touch`` runs the perturbed rates physics only. Speed is measured with all cameras
and touch at the default sizes (128 x 128 RGB, 240 x 320 tactile) and with rendering off, over the
expert's own trajectory. Prints a Markdown table and, last, one JSON line.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np


def expert_rates(task: str, episodes: int, seed: int) -> dict:
    from tasks.rollout import RolloutConfig, run_rollouts
    t = time.perf_counter()
    s = run_rollouts(RolloutConfig(task=task, episodes=episodes, seed=seed, expert=True, cameras=False),
                     progress=lambda r: print(f"  {task} seed {r.seed}: {'ok' if r.success else 'FAIL'} "
                                              f"{r.steps} steps", flush=True))
    s["wall_s"] = time.perf_counter() - t
    return s


def perturbed_rates(task: str, episodes: int, seed: int, perturb: str, touch: bool = True) -> dict:
    from randomization.sampling import draw_episode
    from randomization.specs import PRESETS
    from randomization.episode_env import env_spec, start_episode
    from tasks.base import MAX_STEPS
    env = env_spec(task, views=(), tactile=touch).make()
    t, ok, steps, applied, failed = time.perf_counter(), 0, [], 0, []
    for ep in range(episodes):
        draw = draw_episode(PRESETS[f"paper-{perturb}"], seed, env.env_id, ep)
        obs, info, names = start_episode(env, draw)  # the evaluator's reset into a draw (perturbations only)
        applied += f"perturb.{perturb}" in names
        expert = env.expert()
        for n in range(MAX_STEPS[env.env_id]):
            obs, _, term, trunc, info = env.step(expert.act(obs, info))
            if term or trunc:
                break
        ok += bool(info["success"])
        if not info["success"]:
            failed.append(ep)
        steps.append(n + 1)
        print(f"  {task} {perturb} episode {ep}: {'ok' if info['success'] else 'FAIL'} {n + 1} steps "
              f"{json.dumps(draw.values[perturb])}", flush=True)
    env.close()
    wall = time.perf_counter() - t
    return {"success_rate": ok / episodes, "episodes": episodes, "applied": applied, "mean_steps": float(np.mean(steps)),
            "steps_per_second": sum(steps) / wall, "wall_s": wall, "touch": touch,
            "failed_episodes": failed}


def expert_episodes(task: str, seeds: range, max_steps: int, tactile_scale: float, log=None) -> list[dict]:
    """The expert on each seed, touch on at ``tactile_scale`` (the gel's contact physics does not depend on the
    image size), cameras off. Per episode: success, steps, failure reason, and the gel's hold over the final
    steps (``last_gel_contact``: steps from the end to the last step with gel contact, 0 = at the last step),
    which the drop test (tasks.outcome.HOLD_STEPS) must leave a margin to."""
    from randomization.episode_env import env_spec
    from tasks.outcome import failure_reason
    env = env_spec(task, views=(), tactile_scale=tactile_scale).make()
    rows = []
    for seed in seeds:
        t = time.perf_counter()
        obs, info = env.reset(seed=seed)
        expert, touching = env.expert(), []
        for n in range(max_steps):
            obs, _, term, trunc, info = env.step(expert.act(obs, info))
            touching.append(bool(info["gel_contact"]))
            if term or trunc:
                break
        last = next((i for i, c in enumerate(reversed(touching)) if c), len(touching))
        row = {"task": env.env_id, "seed": seed, "success": bool(info["success"]), "steps": n + 1,
               "failure": failure_reason(info, touching), "last_gel_contact": last,
               "wall_s": round(time.perf_counter() - t, 2)}
        rows.append(row)
        print(f"  {env.env_id} seed {seed}: {'ok' if row['success'] else row['failure']} {row['steps']} steps",
              flush=True)
        if log is not None:
            log.write(json.dumps(row) + "\n")
            log.flush()
    env.close()
    return rows


def expert_limits(task: str, derive: range, held_out: range, tactile_scale: float = 0.25, log=None) -> dict:
    """Issue 29's per-task evaluation limit: 2 x the p95 of the expert's successful episode lengths over the
    ``derive`` seeds (run under the registered limit), rounded up to 10 steps; then the expert's success on
    the ``held_out`` seeds under that limit."""
    from tasks.base import MAX_STEPS, resolve_task
    env_id = resolve_task(task)
    rows = expert_episodes(env_id, derive, MAX_STEPS[env_id], tactile_scale, log)
    ok = [r["steps"] for r in rows if r["success"]]
    p95 = float(np.percentile(ok, 95)) if ok else float("nan")
    limit = int(math.ceil(2 * p95 / 10.0) * 10) if ok else MAX_STEPS[env_id]
    held = expert_episodes(env_id, held_out, limit, tactile_scale, log)
    return {"task": env_id, "derive_seeds": [derive.start, derive.stop - 1], "derive_success": len(ok) / len(rows),
            "p95_steps": p95, "median_steps": float(np.median(ok)) if ok else None, "limit": limit,
            "registered_limit": MAX_STEPS[env_id],
            "held_out_seeds": [held_out.start, held_out.stop - 1],
            "held_out_success": sum(r["success"] for r in held) / len(held),
            "held_out_failures": [(r["seed"], r["failure"]) for r in held if not r["success"]],
            "min_last_gel_contact_success": min((r["last_gel_contact"] for r in rows + held if r["success"]),
                                                default=None),
            "max_last_gel_contact_success": max((r["last_gel_contact"] for r in rows + held if r["success"]),
                                                default=None)}


def control_rate(task: str, steps: int, render: bool, seed: int = 0) -> float:
    import gymnasium

    import tasks
    from tasks.base import resolve_task
    # 128 px: the size BENCHMARKS.md's rendering figure was measured at (EnvConfig's default then; now
    # tacsim.view_cameras.DEFAULT_CAMERA_SIZE, 96, as every command renders).
    cfg = tasks.EnvConfig(camera_height=128, camera_width=128) if render else tasks.EnvConfig(cameras=False, tactile=False)
    env = gymnasium.make(resolve_task(task), config=cfg)
    obs, info = env.reset(seed=seed)
    expert = env.unwrapped.expert()
    obs, *_ , info = env.step(expert.act(obs, info))  # first render compiles shaders: not timed
    n, t = 0, time.perf_counter()
    while n < steps:
        obs, _, term, trunc, info = env.step(expert.act(obs, info))
        n += 1
        if term or trunc:
            obs, info = env.reset(seed=seed + n)
            expert = env.unwrapped.expert()
    rate = n / (time.perf_counter() - t)
    env.close()
    return rate


def main() -> None:
    import tasks
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="*", default=None)
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--only", choices=("rates", "speed", "limits"), default=None,
                    help="limits: issue 29's per-task evaluation step limits (2 x p95 of the expert's lengths over "
                         "--episodes draws from --seed) and the expert's success on --held-out draws from "
                         "--held-out-seed under them")
    ap.add_argument("--held-out", type=int, default=20)
    ap.add_argument("--held-out-seed", type=int, default=5000)
    ap.add_argument("--log", default=None, help="append one JSON line per episode to this file")
    ap.add_argument("--perturb", choices=("grasp", "target", "height"), default=None,
                    help="expert rates under one of the paper's perturbations (see the module docstring)")
    ap.add_argument("--touch", action=argparse.BooleanOptionalAction, default=True,
                    help="perturbed rates with the GelSight sensor on (default) or physics only")
    args = ap.parse_args()
    ids = [tasks.resolve_task(t) for t in (args.tasks or sorted(tasks.TASKS))]
    if args.only == "limits":
        log = open(args.log, "a") if args.log else None
        res = [expert_limits(t, range(args.seed, args.seed + args.episodes),
                             range(args.held_out_seed, args.held_out_seed + args.held_out), log=log) for t in ids]
        print("| task | p95 steps (derive) | limit | registered | derive success | held-out success | gel hold margin |")
        print("|---|---|---|---|---|---|---|")
        for r in res:
            print(f"| {r['task']} | {r['p95_steps']:.0f} | {r['limit']} | {r['registered_limit']} | "
                  f"{r['derive_success']:.0%} | {r['held_out_success']:.0%} | {r['max_last_gel_contact_success']} |")
        print(json.dumps(res))
        return
    out = {}
    for env_id in ids:
        row = {}
        if args.only in (None, "rates") and args.perturb:
            s = perturbed_rates(env_id, args.episodes, args.seed, args.perturb, touch=args.touch)
            row.update(success_rate=s["success_rate"], episodes=s["episodes"], perturbed=s["applied"],
                       mean_steps=s["mean_steps"], physics_steps_per_s=s["steps_per_second"], touch=s["touch"],
                       wall_s=s["wall_s"], failed_episodes=s["failed_episodes"])
        elif args.only in (None, "rates"):
            s = expert_rates(env_id, args.episodes, args.seed)
            row.update(success_rate=s["success_rate"], alignment_rate=s.get("alignment_rate"), episodes=s["episodes"],
                       mean_steps=s["mean_steps"], physics_steps_per_s=s["steps_per_second"], wall_s=s["wall_s"],
                       failed_seeds=[e["seed"] for e in s["episodes_detail"] if not e["success"]])
        if args.only in (None, "speed"):
            row["steps_per_s_render"] = control_rate(env_id, args.steps, render=True)
            row["steps_per_s_no_render"] = control_rate(env_id, args.steps, render=False)
        out[env_id] = row
    print("| task | episodes | success | alignment | mean steps | steps/s (cameras+touch) | steps/s (no render) |")
    print("|---|---|---|---|---|---|---|")
    for env_id, r in out.items():
        f = lambda k, fmt: (fmt.format(r[k]) if r.get(k) is not None else "-")  # noqa: E731
        print(f"| {env_id} | {r.get('episodes', '-')} | {f('success_rate', '{:.0%}')} | {f('alignment_rate', '{:.0%}')} "
              f"| {f('mean_steps', '{:.0f}')} | {f('steps_per_s_render', '{:.2f}')} | {f('steps_per_s_no_render', '{:.1f}')} |")
    print(json.dumps(out))
    _ = np


if __name__ == "__main__":
    main()
