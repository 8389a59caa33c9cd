"""Which shards a run has: a shard is a task and a range of its draws; the first round covers draws 0..N-1
of every task, each later round the further draws a task still needs, within the draw budget."""

from __future__ import annotations

from dataclasses import dataclass

from randomization.generate_config import GenerateConfig


@dataclass(frozen=True)
class ShardPlan:
    shard: int
    task: str
    task_index: int
    episodes: tuple[int, ...]        # per-task draw numbers (seed stream indices)
    first_global_episode: int        # provisional episode_index of the first one (finalize numbers 0..N-1)


PROVISIONAL_STRIDE = 1_000_000  # draws per task can never reach it (a budget is a few times N)


def plan_round(cfg: GenerateConfig, first_shard: int, draws: dict[str, range]) -> list[ShardPlan]:
    """Shards for the given draws of each task, numbered from `first_shard` in task order.

    Provisional episode indices are task_index * PROVISIONAL_STRIDE + draw: unique and the same in every
    run and resume, whatever the draw budget; `finalize` renumbers the kept episodes 0..N-1 in (task,
    draw) order."""
    plans, shard = [], first_shard
    for ti, task in enumerate(cfg.tasks):
        r = draws.get(task)
        if not r:
            continue
        for start in range(r.start, r.stop, cfg.shard_size):
            eps = tuple(range(start, min(start + cfg.shard_size, r.stop)))
            plans.append(ShardPlan(shard, task, ti, eps, ti * PROVISIONAL_STRIDE + start))
            shard += 1
    return plans


def plan_shards(cfg: GenerateConfig) -> list[ShardPlan]:
    """The first round: draws 0..N-1 of every task (all of them when no expert fails)."""
    return plan_round(cfg, 0, {t: range(0, cfg.episodes) for t in cfg.tasks})


def next_draws(cfg: GenerateConfig, kept: dict[str, int], drawn: dict[str, int]) -> dict[str, range]:
    """The next round: for every task short of N kept demonstrations, as many further draws as it is short,
    within the draw budget. Depends only on earlier rounds' outcomes, which are deterministic, so a
    resumed run plans the same shards."""
    out = {}
    for t in cfg.tasks:
        need = cfg.episodes - kept[t]
        if need > 0 and drawn[t] < cfg.draw_budget:
            out[t] = range(drawn[t], min(drawn[t] + need, cfg.draw_budget))
    return out
