"""The evaluation config: everything that determines an eval folder's records."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

BACKENDS = ("local", "ray")
# Fields that change how fast a run goes or where it writes, not what it records: a resumed run may
# change them (ray instead of local, 4 workers instead of 2, the same folder spelt another way).
NOT_IDENTITY = ("workers", "backend", "out")
# Fields added after evaluation folders were written: at their default (the value those folders ran at) they
# stay out of a folder's identity, so the folders still resume.
ADDED_LATER = ("placement_scale", "execute_contact", "ensemble", "end_lost_part", "sensor")


@dataclass(frozen=True)
class EvalConfig:
    """What `tacsim eval` runs (JSON-serialisable; saved in DIR/eval_config.json).

    Attributes:
        policy: "expert" (the task's scripted expert), "random" (uniform actions), the path of a
            policy checkpoint (loaded with ``policy.load``), or "module:callable" returning a policy.
        tasks: task ids or short names, or ("all",) for every task the suite applies to.
        episodes: episodes per task (the paper: 25 lightbulb and plug, 15 the others).
        out: the output folder (created; an existing one must be an eval folder of the same command).
        seed: the evaluation's global seed: episode e of task t draws from SeedSequence(seed, t, e).
        suite: a shipped suite name (randomization/suites/) or the path of a suite YAML.
        workers: worker processes (1: this process).
        backend: "local" (spawned processes) or "ray".
        execute: actions executed per chunk before re-planning; None: the policy's n_action_steps.
        execute_contact: while the held part (or tool) presses on the world (the wrist force reading
            ``ft_force_n`` above the factory's contact.environment threshold), re-plan after at most this
            many actions of a chunk; None: every chunk runs ``execute`` actions.
        ensemble: ACT-style temporal ensembling (policy.eval.ensemble): query at every step and execute the
            weighted mean of the overlapping chunks' targets, weight exp(-ensemble * i), i = 0 the oldest;
            None: off (chunks run open loop). Only for policies that predict controller targets, and not
            with ``execute`` or ``execute_contact``.
        end_lost_part: end an episode once the held part is lost (the gel off it for the task's
            ``lost_part_steps``, tasks.outcome.part_lost) as the failure dropped_part, instead of running it to
            the step limit; saves the evaluation's time, not its outcomes (no recorded success came back from
            so long a gap: tasks.base.Task.lost_part_steps).
        video_episodes: record MP4s of the first V episodes of each task.
        max_steps: cap on control steps per episode; None: the task's evaluation limit
            (``Task.eval_max_steps``: twice the p95 of its expert's episode lengths).
        placement_scale: the tasks' spread of initial placements (tasks.base.Task.placement), in [0, 1];
            evaluate a policy at the spread its demonstrations were drawn with.
        sensor: a sensor YAML (tacsim.gelsight.config) the envs run; None: the shipped GelSight Mini
            (calibrated optics). Stored resolved (an absolute path; the shipped YAML named explicitly is
            None), so two spellings are one command; loaded once, by ``plan_eval``.
    """

    policy: str
    tasks: tuple[str, ...]
    episodes: int
    out: str
    seed: int = 1000
    suite: str = "nominal"
    workers: int = 1
    backend: str = "local"
    execute: int | None = None
    execute_contact: int | None = None
    ensemble: float | None = None
    end_lost_part: bool = False
    video_episodes: int = 0
    max_steps: int | None = None
    placement_scale: float = 1.0
    sensor: str | None = None

    def __post_init__(self) -> None:
        from tacsim.gelsight.config import sensor_yaml_option
        object.__setattr__(self, "sensor", sensor_yaml_option(self.sensor))
        tasks = (self.tasks,) if isinstance(self.tasks, str) else tuple(self.tasks)
        object.__setattr__(self, "tasks", tasks)
        if not tasks:
            raise ValueError("name at least one task (--task NAME or --task all)")
        if not self.policy:
            raise ValueError("--policy is required: a checkpoint path, expert or random")
        for name, v, lo in (("--episodes", self.episodes, 1), ("--workers", self.workers, 1),
                            ("--video-episodes", self.video_episodes, 0), ("--seed", self.seed, 0)):
            if not isinstance(v, int) or isinstance(v, bool) or v < lo:
                raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
        for name, v in (("--execute", self.execute), ("--max-steps", self.max_steps),
                        ("--execute-contact", self.execute_contact)):
            if v is not None and (not isinstance(v, int) or isinstance(v, bool) or v < 1):
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if self.ensemble is not None:
            if isinstance(self.ensemble, bool) or not isinstance(self.ensemble, (int, float)) \
                    or not math.isfinite(self.ensemble) or self.ensemble < 0:
                raise ValueError(f"--ensemble must be a number >= 0 (the decay m of the weights exp(-m i)), "
                                 f"got {self.ensemble!r}")
            if self.execute is not None or self.execute_contact is not None:
                raise ValueError("--ensemble queries the policy at every step: drop --execute/--execute-contact")
        if not isinstance(self.end_lost_part, bool):
            raise ValueError(f"end_lost_part must be true or false, got {self.end_lost_part!r}")
        if self.backend not in BACKENDS:
            raise ValueError(f"--backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        if not self.out:
            raise ValueError("--out DIR is required")
        from tasks.base import check_placement_scale
        check_placement_scale(self.placement_scale)

    def to_dict(self) -> dict:
        return asdict(self)
