"""Trace a trained policy's insertion episodes step by step: what an evaluation record does not keep.

    python bench/trace_insertion.py POLICY.pt EPISODES [--task PegInHole] [--seed 1000] [--placement-scale 0.1]
        [--every 3]

EPISODES is a comma list of episode indices of `tacsim eval --seed SEED` (the same draws). Each printed line is
one control step: the phase, the part's depth below the mouth and offset from the axis (mm), its tilt (deg), the
part's position in the hand (mm, tcp frame: its z falls when the part slides up through the grasp), the
robot's own contact force on the counterpart (N: the fingertips on the board), the preload (controller target
minus tcp, mm) and the part's contact force (N). results/PILOTS.md "Interface pilot, second part" read its failures
with it: every traced interaction failure had slid 6.6-20.2 mm up through the grasp.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("policy")
    ap.add_argument("episodes", help="comma list of episode indices")
    ap.add_argument("--task", default="PegInHole")
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--placement-scale", type=float, default=0.1)
    ap.add_argument("--every", type=int, default=3, help="print every N-th step (default 3)")
    args = ap.parse_args()

    from policy.eval import runner
    from policy.eval.config import EvalConfig
    from randomization.suites import Suite

    eps = [int(x) for x in args.episodes.split(",")]
    cfg = EvalConfig(policy=args.policy, tasks=(args.task,), episodes=max(eps) + 1, seed=args.seed, workers=1,
                     placement_scale=args.placement_scale, out="/tmp/trace_insertion_unused")
    plan, policy = runner.plan_eval(cfg)
    suite = Suite.from_dict(plan["suite"])
    task_id = plan["tasks"][0]
    for ep in eps:
        env, randomizer = runner._worker_env(task_id, plan["requirements"], False, suite, args.placement_scale)
        t = env.unwrapped.task
        if not hasattr(t, "part_in_target"):
            raise SystemExit(f"{task_id} is not an insertion task (tasks.insertion.InsertionTask)")
        lines = []
        step = env.step

        def traced(action, step=step):
            obs, r, term, trunc, info = step(action)
            ev = t.evaluate()
            hand = (t.robot.tcp_pose().inv() * t.part_pose()).p * 1000.0
            fingers = sum(c[9] for c in t.world.pb.getContactPoints(bodyA=t.robot.uid, bodyB=t.target_body.uid))
            pre = (obs["observation.controller_target"][:3] - obs["observation.state"][:3]) * 1000.0
            lines.append(f"{len(lines):4d} {info['phase']:12s} depth {ev['insertion_depth_mm']:6.2f} "
                         f"off {ev['lateral_error_mm']:5.2f} tilt {ev['tilt_deg']:4.1f} "
                         f"hand {hand[0]:5.1f} {hand[1]:5.1f} {hand[2]:5.1f} fingers {fingers:5.1f} "
                         f"preload {pre[0]:5.1f} {pre[1]:5.1f} {pre[2]:6.1f} part {info.get('ft_force_n', 0.0):5.1f}")
            return obs, r, term, trunc, info

        env.step = traced
        try:
            rec = runner.run_episode(env, randomizer, policy, plan, suite, task_id, ep)
        finally:
            env.step = step
        print(f"== episode {ep}: {rec['final_phase']} after {rec['steps']} steps")
        print("\n".join(lines[::args.every] + ([lines[-1]] if lines and (len(lines) - 1) % args.every else [])))
    runner.close_worker_envs()


if __name__ == "__main__":
    main()
