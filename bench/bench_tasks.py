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
    from tasks.base import MAX_STEPS
    from tasks.env import EnvConfig, TacsimEnv
    env = TacsimEnv(task, EnvConfig(cameras=False, tactile=touch))
    t, ok, steps, applied, failed = time.perf_counter(), 0, [], 0, []
    for ep in range(episodes):
        draw = draw_episode(PRESETS[f"paper-{perturb}"], seed, env.env_id, ep)
        obs, info = env.reset(seed=draw.env_seed, options={"randomization": draw.values})
        applied += f"perturb.{perturb}" in env.task.applied_randomization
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


def control_rate(task: str, steps: int, render: bool, seed: int = 0) -> float:
    import gymnasium

    import tasks
    from tasks.base import resolve_task
    cfg = tasks.EnvConfig() if render else tasks.EnvConfig(cameras=False, tactile=False)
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
    ap.add_argument("--only", choices=("rates", "speed"), default=None)
    ap.add_argument("--perturb", choices=("grasp", "target", "height"), default=None,
                    help="expert rates under one of the paper's perturbations (see the module docstring)")
    ap.add_argument("--touch", action=argparse.BooleanOptionalAction, default=True,
                    help="perturbed rates with the GelSight sensor on (default) or physics only")
    args = ap.parse_args()
    ids = [tasks.resolve_task(t) for t in (args.tasks or sorted(tasks.TASKS))]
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
