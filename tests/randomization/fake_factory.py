"""A data factory without simulation for fast tests: `fake_shards` swaps `run_shard` for one that writes
synthetic episodes through the real writer, so the planner, writer, finalizer and dataset tools run
for real."""

import numpy as np

import randomization.factory as factory
from randomization.dataset import layout
from randomization.dataset.writer import EpisodeRecord, write_shard
from tasks.env import CONTROLLER_TARGET

FEATURES = [layout.Feature("observation.state", "float32", (7,)),
            layout.Feature(CONTROLLER_TARGET, "float32", (6,), ("x", "y", "z", "rx", "ry", "rz")),
            layout.Feature("action", "float32", (7,))]


def fake_shards(monkeypatch, fails: dict[str, set[int]], calls: list, views: tuple[str, ...] = (),
                before_issue_30: bool = False, lossy_cameras: bool = False):
    """run_shard without simulation: draw `ep` of `task` fails (timeout) iff it is in fails[task]; the rest
    is the real writer, planner and finalizer. Runs in-process (workers 1). `views`: camera streams
    (32 px, black frames) to add, for consumers that need them (policies). `before_issue_30`: shards as the
    factory wrote them before it recorded observation.controller_target; `lossy_cameras`: before it stored
    the camera streams losslessly (issue 30, requirement 5)."""
    features = [f for f in FEATURES if not (before_issue_30 and f.key == CONTROLLER_TARGET)]
    features += [layout.Feature(f"observation.images.{v}", "video", (32, 32, 3)) for v in views]

    def run_shard(cfg_dict, plan_dict):
        cfg = factory.config_from_dict(cfg_dict)
        plan = factory.ShardPlan(**{**plan_dict, "episodes": tuple(plan_dict["episodes"])})
        calls.append((plan.shard, plan.task, plan.episodes))
        records, failed = [], []
        for ep in plan.episodes:
            ok = ep not in fails.get(plan.task, set())
            summary = {"episode": ep, "task": plan.task, "success": ok, "failure": None if ok else "timeout"}
            if not ok:
                failed.append(summary)
            if ok or cfg.keep_failures:
                n = 3 + ep % 2
                # The target at rest on the tcp: what a still expert's frames hold.
                frames = {"observation.state": np.full((n, 7), ep, np.float32), "action": np.zeros((n, 7), np.float32),
                          CONTROLLER_TARGET: np.full((n, 6), ep, np.float32),
                          **{f"observation.images.{v}": np.zeros((n, 32, 32, 3), np.uint8) for v in views}}
                meta = {"success": ok, "draw": {"episode_index": ep, "task": plan.task, "global_seed": cfg.seed}}
                records.append(EpisodeRecord(plan.first_global_episode + ep - plan.episodes[0], plan.task_index,
                                             f"do {plan.task}", frames, meta, draw_index=ep))
        write_shard(factory.Path(cfg.out), plan.shard, records, features, 20.0,
                    {"task": plan.task, "planned_episodes": list(plan.episodes), "failed": failed, "config": cfg_dict,
                     "versions": factory.shard_versions(cfg.sensor_config())}, lossless_cameras=not lossy_cameras)
        return {"shard": plan.shard, "episodes": len(records), "failed": len(failed),
                "frames": sum(r.length for r in records), "seconds": 0.0}

    monkeypatch.setattr(factory, "run_shard", run_shard)
