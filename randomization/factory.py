"""The data factory: expert episodes under randomization -> a dataset in the LeRobot v3 layout.

The unit of work is a shard (a task and a range of its episodes). `run_shard` builds an env, runs
the expert on each episode with the episode's own draw from SeedSequence(seed, task, episode),
keeps the successful demonstrations, logs the failed ones, and writes the shard atomically. The
same function runs in a local process pool or as Ray tasks; resume skips shards whose manifest
verifies, so a killed run continues where it stopped with identical episodes.

This module runs the rounds (`generate`); its parts, one job each, are re-exported from here:
generate_config (the command and its identity), shard_plan (which shards), episode_recording
(`run_shard`: one shard's episodes), shard_provenance (the versions a manifest records) and
output_folder (who owns --out, what a resume refuses).
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

from randomization.dataset import layout
from randomization.dataset.writer import clean_partial, finalize, list_manifests, shard_is_complete
# The factory's parts, by job; re-exported here, where most callers and tests import them from.
from randomization.episode_env import apply_draw
from randomization.episode_recording import episode_sensor_config, features_for, make_env, run_episode, run_shard
from randomization.generate_config import MODES, GenerateConfig, config_from_dict
from randomization.output_folder import OWNER_MARKER, check_resumable, claim_out_dir, take_back
from randomization.shard_plan import PROVISIONAL_STRIDE, ShardPlan, next_draws, plan_round, plan_shards
from randomization.shard_provenance import SHARD_PACKAGES, shard_versions
from tasks.step_facts import ENV_CONTACT_N

__all__ = ["ENV_CONTACT_N", "MODES", "OWNER_MARKER", "PROVISIONAL_STRIDE", "SHARD_PACKAGES", "WORKER_MAX_SHARDS",
           "GenerateConfig", "NotEnoughDemonstrations", "ShardPlan", "apply_draw", "config_from_dict",
           "episode_sensor_config", "features_for", "generate", "make_env", "next_draws", "plan_round", "plan_shards",
           "run_episode", "run_shard", "shard_versions"]

WORKER_MAX_SHARDS = 16  # shards a worker process runs before it is replaced


class NotEnoughDemonstrations(ValueError):
    """A task's expert failed so often that the draw budget ran out before N demonstrations were kept."""


def _run_jobs(cfg: GenerateConfig, plans: list[ShardPlan], on_result, pool=None) -> None:
    """One round's shards: in this process (1 worker), in `pool` (the local backend's WorkerPool, kept
    across rounds so later rounds find warm workers), or as Ray tasks."""
    jobs = [(cfg.to_dict(), asdict(p)) for p in plans]
    if not jobs:
        return
    if cfg.backend == "ray":
        from randomization.ray_backend import run_with_ray
        run_with_ray(jobs, cfg.workers, on_result, fn=run_shard)
    elif pool is None:
        for j in jobs:
            on_result(run_shard(*j))
    else:
        pool.run(jobs, on_result)


def generate(cfg: GenerateConfig, progress: bool = True) -> dict:
    """Run (or resume) every shard, then finalize. Returns the final summary.

    `cfg.episodes` is the number of demonstrations kept per task: shards are run in rounds, the first
    over draws 0..N-1, each later one over as many further draws as a task is still short (failed
    expert episodes are logged in the manifests, not stored), up to `cfg.draw_budget` draws.

    A run that stops (an error, Ctrl-C) before its first shard is finished takes back what it wrote
    into a new or empty folder: a refused command leaves nothing behind.

    Raises:
        NotEnoughDemonstrations: a task still short after its budget (the dataset is finalized with
            what was kept first, so it is valid and resumable with a larger --max-draws).
    """
    root = Path(cfg.out)
    if root.is_dir():
        check_resumable(cfg)  # another tacsim command's folder: refused by what differs
    # What this run may take back: the folders it creates, or the entries it adds to an empty folder
    # (one with only empty sub-folders; claim_out_dir refuses anything else that is not its own).
    created, before = None, None
    if not root.exists():
        created = root.absolute()
        while not created.parent.exists():
            created = created.parent
    elif root.is_dir() and not (root / OWNER_MARKER).is_file() and not list_manifests(root):
        before = set(root.rglob("*"))
    claim_out_dir(cfg)
    try:
        return _generate(cfg, root, progress)
    except BaseException:
        if (created or before is not None) and not list_manifests(root):
            take_back(root, created, before)
        raise


def _generate(cfg: GenerateConfig, root: Path, progress: bool) -> dict:
    from tqdm import tqdm

    from randomization.dataset.info import failures_by_task
    from randomization.dataset.manifest import load_manifest
    clean_partial(root)
    t0 = time.perf_counter()
    bar = tqdm(total=cfg.episodes * len(cfg.tasks), unit="ep", disable=not progress, desc="generating")
    stats = {"episodes": 0, "failed": 0, "frames": 0}
    kept = {t: 0 for t in cfg.tasks}
    drawn = {t: 0 for t in cfg.tasks}

    def on_result(r: dict) -> None:
        for k in stats:
            stats[k] += r[k]
        bar.update(r["episodes"])
        postfix = {"failed": stats["failed"]}
        if stats["frames"]:  # no rate to show until a shard has kept frames
            postfix["frames/s"] = f"{stats['frames'] / (time.perf_counter() - t0):.1f}"
        bar.set_postfix(postfix)

    pool = None
    if cfg.backend == "local" and cfg.workers > 1:
        from randomization.local_backend import WorkerPool
        pool = WorkerPool(cfg.workers, run_shard, max_tasks_per_child=WORKER_MAX_SHARDS)
    try:  # the bar closes before an error or Ctrl-C propagates, so the CLI's message is the last line
        draws, next_shard = {t: range(0, cfg.episodes) for t in cfg.tasks}, 0
        while draws:
            plans = plan_round(cfg, next_shard, draws)
            next_shard += len(plans)
            done = [p for p in plans if shard_is_complete(root, p.shard)]
            bar.update(sum(len(load_manifest(root, layout.manifest_path(p.shard))["episodes"]) for p in done))
            _run_jobs(cfg, [p for p in plans if p not in done], on_result, pool)
            for p in plans:
                m = load_manifest(root, layout.manifest_path(p.shard))
                kept[p.task] += len(m["episodes"])
                drawn[p.task] = max(drawn[p.task], p.episodes[-1] + 1)
            draws = next_draws(cfg, kept, drawn)
    finally:
        bar.close()
        if pool is not None:
            pool.close()  # after an exception the pool has already stopped its workers
    from tacsim.gelsight.config import sensor_model_id

    sensor = cfg.sensor_config()
    info = finalize(root, {"tacsim_generate": cfg.to_dict(),
                           "tacsim_sensor": {"id": sensor_model_id(sensor), "config": sensor.to_dict()}})
    manifests = list_manifests(root)
    failures = failures_by_task(manifests)
    summary = {"episodes": info["total_episodes"], "frames": info["total_frames"],
               "failed": sum(sum(r.values()) for r in failures.values()), "kept": kept, "draws": drawn,
               "failures": failures, "seconds": round(time.perf_counter() - t0, 2), "out": str(root),
               "mode": cfg.mode, "new_episodes": stats["episodes"], "new_frames": stats["frames"]}
    short = [t for t in cfg.tasks if kept[t] < cfg.episodes]
    if short:
        def why(t):
            reasons = ", ".join(f"{n} {r}" for r, n in sorted(failures.get(t, {}).items()))
            return f"{t}: {kept[t]} of {cfg.episodes} kept after {drawn[t]} draws ({reasons or 'no failures logged'})"
        raise NotEnoughDemonstrations(
            "the expert failed too often: " + "; ".join(why(t) for t in short) + f". The dataset in {root} holds "
            f"what was kept ({info['total_episodes']} episodes, valid); rerun with a larger --max-draws (now "
            f"{cfg.draw_budget}) to add draws, or --keep-failures to store failed episodes flagged")
    return summary
