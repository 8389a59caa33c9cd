"""One shard's work: its env, each episode's draw applied, the expert run and every frame recorded, the
successful demonstrations (or all, with keep_failures) written as the shard (`run_shard`, in any process)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from randomization.dataset import layout
from randomization.dataset.writer import EpisodeRecord, write_shard
from randomization.episode_env import start_episode
from randomization.generate_config import GenerateConfig, config_from_dict
from randomization.sampling import draw_episode
from randomization.shard_plan import ShardPlan
from randomization.shard_provenance import shard_versions
from tacsim.view_cameras import CAMERA_VIEWS
from tasks.step_facts import StepFacts


def features_for(cfg: GenerateConfig, env) -> list[layout.Feature]:
    from tacsim.obs_keys import CONTROLLER_TARGET
    h = w = cfg.camera_size
    th, tw = env.observation_space["observation.tactile.image"].shape[:2]
    n_markers = env.observation_space["observation.tactile.markers"].shape[0]
    views = CAMERA_VIEWS if cfg.mode == "full" else cfg.cmp_views
    feats = [layout.Feature("observation.state", "float32", (7,), ("x", "y", "z", "rx", "ry", "rz", "gripper")),
             # In every mode: the policy's labels and its preload state are made from it (issue 30).
             layout.Feature(CONTROLLER_TARGET, "float32", (6,), ("x", "y", "z", "rx", "ry", "rz")),
             layout.Feature("action", "float32", (7,), ("dx", "dy", "dz", "drx", "dry", "drz", "gripper")),
             layout.Feature("observation.previous_action", "float32", (7,)),
             layout.Feature("phase", "int64", (1,)),
             layout.Feature("contact", "int64", (1,)),
             layout.Feature("contact.environment", "int64", (1,)),
             layout.Feature("observation.tactile.normal_force", "float32", (1,))]
    if cfg.mode == "full":
        # Flat, x and y interleaved (LeRobot reads a 2-D shape as nested lists): layout.Feature.
        feats += [layout.Feature("observation.tactile.markers", "float32", (2 * n_markers,),
                                 layout.xy_names("marker", n_markers)),
                  layout.Feature("next.success", "int64", (1,))]
    feats += [layout.Feature(f"observation.images.{v}", "video", (h, w, 3)) for v in views]
    feats.append(layout.Feature("observation.tactile.image", "video", (th, tw, 3)))
    return feats


def make_env(cfg: GenerateConfig, task: str):
    """A shard's env for `task`: the episode seam's (randomization.episode_env.env_spec) with the command's sensor."""
    from randomization.episode_env import env_spec
    return env_spec(task, cfg.spec.dr, cfg.placement_scale, **cfg.env_choices()).make(cfg.sensor_config())


def episode_sensor_config(cfg: GenerateConfig, draw_values: dict):
    """The sensor config an episode of this command ran with: the command's sensor at its tactile
    scale (the env's), with the episode's tactile draw applied (EpisodeDraw.values; apply_draw)."""
    from randomization.sensor_dr import randomized_sensor_config
    from tacsim.gelsight.config import scaled_sensor_config
    return randomized_sensor_config(scaled_sensor_config(cfg.sensor_config(), cfg.tactile_scale),
                                    draw_values.get("tactile"))


def run_episode(env, cfg: GenerateConfig, plan: ShardPlan, ep: int, scene_randomizer=None, scene_recorder=None):
    """One expert episode. Returns (EpisodeRecord or None, summary dict).

    scene_recorder: the env's tacsim.scene_record.SceneRecorder for the pose record (made here when
    cfg.pose_record and none is given)."""
    from randomization.dataset import pose_record, touch_record
    from randomization.scene_dr import SceneRandomizer
    from tasks.base import MAX_STEPS
    from tacsim.obs_keys import CONTROLLER_TARGET
    draw = draw_episode(cfg.spec, cfg.seed, plan.task, ep)
    obs, info, applied = start_episode(env, draw, scene_randomizer or SceneRandomizer(env))
    facts = StepFacts(info)
    expert = env.expert()
    max_steps = cfg.max_steps or MAX_STEPS[env.env_id]
    views = CAMERA_VIEWS if cfg.mode == "full" else cfg.cmp_views
    rec: dict[str, list] = {k: [] for k in ("observation.state", CONTROLLER_TARGET, "action",
                                            "observation.previous_action", "phase", "contact", "contact.environment",
                                            "observation.tactile.normal_force", "observation.tactile.markers", "next.success",
                                            "observation.tactile.image", *[f"observation.images.{v}" for v in views])}
    prev = np.zeros(7, np.float32)
    touch = [] if cfg.touch_record and env.robot.sensor is not None else None
    scene = [] if cfg.pose_record and env.world.scene is not None else None
    if scene is not None and scene_recorder is None:
        from tacsim.scene_record import SceneRecorder
        scene_recorder = SceneRecorder(env.world, env.cameras)

    def record(obs, action, prev):
        if touch is not None:  # what the sensor's optics were given for this observation, as stored
            touch.append(touch_record.encode(env.touch_record))
        if scene is not None:  # what this observation's cameras were shown (poses mirrored by _observe)
            scene.append(scene_recorder.capture())
        rec["observation.state"].append(obs["observation.state"])
        # The target before `action` is applied, as the env observed it: frame t+1's is where frame t's
        # action moved it (up to the controller's clamp), and minus the state it is the preload.
        rec[CONTROLLER_TARGET].append(obs[CONTROLLER_TARGET])
        rec["action"].append(action)
        rec["observation.previous_action"].append(prev)
        rec["observation.tactile.markers"].append(obs["observation.tactile.markers"])
        rec["observation.tactile.image"].append(obs["observation.tactile.image"])
        for v in views:
            rec[f"observation.images.{v}"].append(obs[f"observation.images.{v}"])

    for _ in range(max_steps):
        action = np.asarray(expert.act(obs, info), np.float32)
        record(obs, action, prev)
        obs, _, terminated, truncated, info = env.step(action)
        facts.add(info)
        rec["next.success"].append([int(info["success"])])
        prev = action
        if terminated or truncated:
            break
    # The final observation is stored too, so the saved labels reach the state the episode ended in
    # (phase "success", the seated part's touch) rather than stopping one step short of it. Its action
    # holds still: zero pose deltas, the gripper command kept (the action's gripper is absolute).
    hold = np.zeros(7, np.float32)
    hold[6] = prev[6]
    record(obs, hold, prev)
    rec["next.success"].append([int(info["success"])])
    # The per-observation columns the env's info gives, one reading for the factory and the evaluator. The
    # contact against free space is the held object (or tool) on the world: the grasped object presses on the
    # gel in almost every frame.
    rec["phase"] = [[i] for i in facts.phase_index]
    rec["contact"] = [[int(c)] for c in facts.tactile_in_contact]
    rec["contact.environment"] = [[int(c)] for c in facts.env_contact]
    rec["observation.tactile.normal_force"] = [[f] for f in facts.gel_force_n]
    from tasks.outcome import SUCCESS_TEST_VERSION
    success = bool(info["success"])
    summary = {"episode": ep, "task": plan.task, "success": success, "steps": len(facts.touching),
               "applied": applied, "unstable": bool(info.get("unstable", False)), "final_phase": info["phase"],
               "draw": draw.to_dict(), "failure": facts.failure(), "success_test": SUCCESS_TEST_VERSION}
    if not success and not cfg.keep_failures:
        return None, summary
    if cfg.mode == "cmp":
        for k in ("observation.tactile.markers", "next.success"):
            rec.pop(k)
    frames = {k: np.asarray(v) for k, v in rec.items()}
    meta = {"success": success, "task": plan.task, "draw": draw.to_dict(), "applied": applied,
            "steps": summary["steps"]}
    if not success:
        meta["failure"] = summary["failure"]  # --keep-failures: stored, flagged
    poses = None if scene is None else pose_record.PoseTrack(scene_recorder.layout, np.stack(scene))
    return EpisodeRecord(plan.first_global_episode + ep - plan.episodes[0], plan.task_index,
                         env.task.instruction, frames, meta, draw_index=ep, touch=touch, poses=poses), summary


def run_shard(cfg_dict: dict, plan_dict: dict) -> dict:
    """Run one shard end to end (in any process). Returns a small summary; writes the shard."""
    cfg = config_from_dict(cfg_dict)
    plan = ShardPlan(**{**plan_dict, "episodes": tuple(plan_dict["episodes"])})
    root = Path(cfg.out)
    t0 = time.perf_counter()
    from randomization.scene_dr import SceneRandomizer
    env = make_env(cfg, plan.task)
    try:
        records, summaries = [], []
        randomizer = SceneRandomizer(env)
        recorder = None
        if cfg.pose_record and env.world.scene is not None:
            from tacsim.scene_record import SceneRecorder
            recorder = SceneRecorder(env.world, env.cameras)
        for ep in plan.episodes:
            rec, s = run_episode(env, cfg, plan, ep, randomizer, recorder)
            summaries.append(s)
            if rec is not None:
                records.append(rec)
        feats = features_for(cfg, env)
    finally:
        env.close()
    failed = [s for s in summaries if not s["success"]]
    write_shard(root, plan.shard, records, feats, env.config.control_hz, {
        "task": plan.task, "task_index": plan.task_index, "planned_episodes": list(plan.episodes), "failed": failed,
        "seeds": {"global_seed": cfg.seed, "episode_seeds": [s["draw"]["env_seed"] for s in summaries]},
        "versions": shard_versions(cfg.sensor_config()), "config": cfg.to_dict(), "seconds": time.perf_counter() - t0,
    }, tactile_compression=cfg.tactile_compression)
    return {"shard": plan.shard, "episodes": len(records), "failed": len(failed),
            "frames": sum(r.length for r in records), "seconds": time.perf_counter() - t0}
