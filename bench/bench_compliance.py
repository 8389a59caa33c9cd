"""Benchmark PyBullet's gel compliance against the sensor's elastic-foundation model (issue 17).

    python bench/bench_compliance.py                          # press rig and two expert episodes per task
    python bench/bench_compliance.py --only press
    python bench/bench_compliance.py --only grasps --tasks PegInHole --seeds 1000 1001
    python bench/bench_compliance.py --compliance penalty     # the constant per-point stiffness (before)
    python bench/bench_compliance.py --only same-physics --seeds 1000   # touch at full vs quarter size
    python bench/bench_compliance.py --only quarter-rates --episodes 20 # expert rates, touch at quarter size
    python bench/bench_compliance.py --only speed --tasks PegInHole PlugInsertion --seeds 1000 1001 1002
    python bench/bench_compliance.py --only holding --tasks PegInHole --seeds 0 1  # a held part in free space

Press rig (`tacsim.press.run_press`): sphere, edge, lying cylinder and cube (radius 4 mm) at 0.5 / 1 /
2 mm; PyBullet's summed normal force on the gel against the foundation's force at the same frame's
indentation, and the gel's stiffness the frame ended with.

Expert grasps: scripted-expert episodes with touch on (quarter-size touch, which gives the same indented
volume as full size within 0.2 %); over each episode's contact frames (the sensor renders an
indentation and PyBullet reports load) the ratio engine / model, p10 / p50 / p90, and the gel's
stiffness p10 / p50 / p90. Prints a Markdown table and, last, one JSON line.

Same physics (`--only same-physics`): the stiffness is fed from the rendered indentation, so the touch
size could change the physics. Each expert episode runs with touch at full size (and the RGB cameras
on) and at quarter size (cameras off); reported: the first control step whose world state digest
differs (none: identical to the end) and both outcomes. `--only quarter-rates`: the expert success
rates of `bench_tasks.py --only rates` (seeds from 1000, touch on, cameras off) with touch at quarter size.

Speed (`--only speed`): what the feedback costs (a stiffness change rebuilds the gel's contact manifolds:
two collision passes). The same expert episodes with the constant penalty and with the foundation,
alternating per episode so that load drifts hit both alike, after one uncounted warm-up episode;
wall seconds per control step (reset included), touch at quarter size, cameras off; the median of the
per-episode ratios.

Holding (`--only holding`): how steady a held part's imprint is under each mode (before the held-part
fix of 2026-12-20 the feedback's fluctuated, docs/sensor.md "Gel mechanics"). Over an expert episode's free-space steps
(approach and pre-contact: the part held, touching nothing else), per mode: the sensor's reported
normal force (mean, sd), the part's rotation and slip in the hand since the first such step,
PyBullet's contact point counts on the gel and the stiffness range (tasks.held_part.held_part_trace).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from tasks.held_part import compliance_env, held_part_trace, sensor_with_compliance


def press_rows(compliance: str) -> list[dict]:
    from tacsim.press import PressConfig, run_press
    rows = []
    for indenter in ("sphere", "edge", "cylinder", "cube"):
        for depth in (0.5, 1.0, 2.0):
            r = run_press(PressConfig(indenter=indenter, radius_mm=4.0, depth_mm=depth,
                                      sensor=sensor_with_compliance(compliance)))
            rows.append({"indenter": indenter, "depth_mm": depth, "measured_depth_mm": r.measured_depth_mm,
                         "model_n": r.frame.normal_force_n, "engine_n": r.engine_normal_force_n,
                         "ratio": r.engine_normal_force_n / max(r.frame.normal_force_n, 1e-9),
                         "points": r.contact_points, "stiffness_n_per_m": r.engine_stiffness_n_per_m})
            print(f"  press {indenter} {depth} mm: model {rows[-1]['model_n']:.2f} N, engine {rows[-1]['engine_n']:.2f} N",
                  flush=True)
    return rows


def grasp_episode(task: str, seed: int, compliance: str, tactile_scale: float = 0.25) -> dict:
    """One expert episode; per contact frame the engine's and the model's normal force on the gel."""
    from tasks.base import MAX_STEPS
    env = compliance_env(task, compliance, tactile_scale)
    sensor = env.robot.sensor
    t = time.perf_counter()
    obs, info = env.reset(seed=seed)
    expert = env.expert()
    model, engine, stiff, points = [], [], [], []
    for n in range(MAX_STEPS[env.env_id]):
        obs, _, term, trunc, info = env.step(expert.act(obs, info))
        if info["tactile_in_contact"] and sensor.engine_normal_force_n > 0:
            model.append(info["tactile_normal_force_n"])
            engine.append(sensor.engine_normal_force_n)
            stiff.append(sensor.contact_stiffness_n_per_m)
            points.append(len(sensor.contacts()))
        if term or trunc:
            break
    env.close()
    ratio = np.asarray(engine) / np.maximum(np.asarray(model), 1e-9)
    pct = (lambda a: [float(x) for x in np.percentile(a, (10, 50, 90))] if len(a) else None)  # noqa: E731
    return {"task": env.env_id, "seed": seed, "success": bool(info["success"]), "steps": n + 1,
            "contact_frames": len(ratio), "ratio_p10_p50_p90": pct(ratio), "stiffness_p10_p50_p90": pct(stiff),
            "model_n_p50": float(np.median(model)) if model else None,
            "points_range": [int(min(points)), int(max(points))] if points else None,
            "wall_s": time.perf_counter() - t,
            "trace": {"model_n": model, "engine_n": engine, "stiffness_n_per_m": stiff}}


def holding(task: str, seed: int, compliance: str) -> dict:
    """One expert episode's free-space steps: how steady the held part and its imprint are."""
    r = held_part_trace(task, seed, compliance)
    return {"task": r["task"], "seed": seed, "compliance": compliance, "free_steps": len(r["model_n"]),
            "force_mean_n": float(np.mean(r["model_n"])), "force_sd_n": float(np.std(r["model_n"])),
            "rotation_max_deg": max(r["turn_deg"]), "slip_max_mm": max(r["slip_mm"]),
            "points": sorted(set(r["points"])),
            "stiffness_range_n_per_m": [min(r["stiffness_n_per_m"]), max(r["stiffness_n_per_m"])]}


def same_physics(task: str, seed: int) -> dict:
    """One expert episode twice, with different observations; where the world states first differ."""
    from randomization.episode_env import env_spec
    from tasks.base import MAX_STEPS
    runs = []
    for spec in (env_spec(task, tactile_scale=1.0),
                 env_spec(task, views=(), tactile_scale=0.25)):
        env = spec.make()
        obs, info = env.reset(seed=seed)
        expert = env.expert()
        digests = []
        for _ in range(MAX_STEPS[env.env_id]):
            obs, _, term, trunc, info = env.step(expert.act(obs, info))
            digests.append(env.world.state_digest())
            if term or trunc:
                break
        env.close()
        runs.append((digests, bool(info["success"])))
    (a, ok_a), (b, ok_b) = runs
    first = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), None)
    if first is None and len(a) != len(b):
        first = min(len(a), len(b))
    return {"task": task, "seed": seed, "steps": [len(a), len(b)], "first_differing_step": first,
            "success_full_size": ok_a, "success_quarter_size": ok_b}


def quarter_rates(task: str, episodes: int) -> dict:
    from tasks.rollout import RolloutConfig, run_rollouts
    t = time.perf_counter()
    s = run_rollouts(RolloutConfig(task=task, episodes=episodes, seed=1000, expert=True, cameras=False,
                                   tactile_scale=0.25))
    return {"task": task, "success_rate": s["success_rate"], "mean_steps": s["mean_steps"],
            "failed_seeds": [e["seed"] for e in s["episodes_detail"] if not e["success"]],
            "wall_s": time.perf_counter() - t}


def main() -> None:
    import tasks
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("press", "grasps", "same-physics", "quarter-rates", "speed", "holding"), default=None)
    ap.add_argument("--episodes", type=int, default=20, help="episodes per task for --only quarter-rates")
    ap.add_argument("--tasks", nargs="*", default=None)
    ap.add_argument("--seeds", nargs="*", type=int, default=[1000, 1001])
    ap.add_argument("--compliance", choices=("foundation", "penalty"), default="foundation")
    ap.add_argument("--traces", default=None, help="write each episode's per-frame forces to this JSON file")
    args = ap.parse_args()
    out: dict = {"compliance": args.compliance}
    if args.only in (None, "press"):
        out["press"] = press_rows(args.compliance)
        print("| indenter | depth | model | engine | engine / model | points | stiffness |")
        print("|---|---|---|---|---|---|---|")
        for r in out["press"]:
            print(f"| {r['indenter']} | {r['depth_mm']} mm | {r['model_n']:.2f} N | {r['engine_n']:.2f} N | "
                  f"{r['ratio']:.2f} | {r['points']} | {r['stiffness_n_per_m']:.0f} N/m |")
    if args.only in (None, "grasps"):
        ids = [tasks.resolve_task(t) for t in (args.tasks or sorted(tasks.TASKS))]
        eps = []
        for env_id in ids:
            for seed in args.seeds:
                e = grasp_episode(env_id, seed, args.compliance)
                eps.append(e)
                print(f"  {env_id} seed {seed}: {'ok' if e['success'] else 'FAIL'}, {e['contact_frames']} contact frames, "
                      f"engine / model {e['ratio_p10_p50_p90']}, {e['wall_s']:.0f} s", flush=True)
        print("| task, seed | contact frames | points | engine / model p10 / p50 / p90 | stiffness p10 / p50 / p90 (N/m) |")
        print("|---|---|---|---|---|")
        f = lambda v, fmt: " / ".join(fmt.format(x) for x in v) if v else "-"  # noqa: E731
        for e in eps:
            print(f"| {e['task']} {e['seed']} | {e['contact_frames']} | {e['points_range']} | "
                  f"{f(e['ratio_p10_p50_p90'], '{:.2f}')} | {f(e['stiffness_p10_p50_p90'], '{:.0f}')} |")
        if args.traces:
            with open(args.traces, "w") as fh:
                json.dump(eps, fh)
        out["grasps"] = [{k: v for k, v in e.items() if k != "trace"} for e in eps]
    if args.only == "same-physics":
        ids = [tasks.resolve_task(t) for t in (args.tasks or sorted(tasks.TASKS))]
        out["same_physics"] = []
        for env_id in ids:
            for seed in args.seeds:
                r = same_physics(env_id, seed)
                out["same_physics"].append(r)
                print(f"  {env_id} seed {seed}: steps {r['steps']}, first differing step {r['first_differing_step']}, "
                      f"success {r['success_full_size']} / {r['success_quarter_size']}", flush=True)
    if args.only == "quarter-rates":
        ids = [tasks.resolve_task(t) for t in (args.tasks or sorted(tasks.TASKS))]
        out["quarter_rates"] = [quarter_rates(env_id, args.episodes) for env_id in ids]
        for r in out["quarter_rates"]:
            print(f"  {r['task']}: {r['success_rate']:.0%}, mean steps {r['mean_steps']:.0f}, failed {r['failed_seeds']}")
    if args.only == "speed":
        ids = [tasks.resolve_task(t) for t in (args.tasks or sorted(tasks.TASKS))]
        per = {"penalty": [], "foundation": []}
        grasp_episode(ids[0], args.seeds[0], "penalty")  # warm-up, not counted: imports, the calibration fit
        for env_id in ids:
            for seed in args.seeds:
                for mode in ("penalty", "foundation"):
                    e = grasp_episode(env_id, seed, mode)
                    per[mode].append(e["wall_s"] / e["steps"])
                    print(f"  {env_id} seed {seed} {mode}: {1000 * per[mode][-1]:.1f} ms/step", flush=True)
        out["speed_ms_per_step"] = {m: 1000 * float(np.mean(v)) for m, v in per.items()}
        pairs = np.asarray(per["foundation"]) / np.asarray(per["penalty"])
        out["speed_ratio_foundation_over_penalty_median"] = float(np.median(pairs))
        print(f"foundation / penalty, per episode pair: median {np.median(pairs):.2f}x "
              f"(range {pairs.min():.2f}-{pairs.max():.2f})")
    if args.only == "holding":
        ids = [tasks.resolve_task(t) for t in (args.tasks or sorted(tasks.TASKS))]
        out["holding"] = [holding(env_id, seed, mode) for mode in ("penalty", "foundation")
                          for env_id in ids for seed in args.seeds]
        for r in out["holding"]:
            print(f"  {r['task']} seed {r['seed']} {r['compliance']}: {r['free_steps']} free steps, force "
                  f"{r['force_mean_n']:.1f} N sd {r['force_sd_n']:.2f} N, rotation {r['rotation_max_deg']:.2f} deg, "
                  f"slip {r['slip_max_mm']:.2f} mm, points {r['points']}, k {r['stiffness_range_n_per_m']}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
