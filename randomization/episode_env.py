"""The episode seam (issue 34): a command's choices -> the env its episodes run in.

`env_spec` is the one place that turns (task, randomization groups, placement scale, camera size and views,
touch) into the task's options and the `tasks.env.EnvConfig`; the data factory (`make_env`), `tacsim eval`
(`policy.eval.runner`), `tacsim rollout`, `dataset rerender` and the benches that build envs as they do all
call it, so an episode of one of them is an episode of the others. The draw is applied where it always was
(`randomization.episode_recording.apply_draw`). Heavy imports stay inside the functions (CLI parsers import this).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from tacsim.view_cameras import DEFAULT_CAMERA_SIZE


def task_options(task: str, dr: tuple[str, ...] = (), placement_scale: float = 1.0) -> dict:
    """The task options an episode env is built with (its scene: `dataset rerender` rebuilds it from them).

    Args:
        task: a registered task id (tasks.base.TASKS).
        dr: the randomization groups drawn (RandomizationSpec.dr).
        placement_scale: the tasks' spread of initial placements (tasks.base.Task.placement).
    """
    import tasks  # noqa: F401  (registers the ids)
    from tasks.base import TASKS
    # Tasks that can vary their clearance load their counterpart's clearance levels only when the
    # physics group is drawn (the parked copies cost a little per physics step).
    kw = {"clearance_levels": True} if "physics" in dr and getattr(TASKS[task], "supports_clearance", False) else {}
    if placement_scale != 1.0:  # the task's own default otherwise (so its kwargs, and cache keys, stay as before)
        kw["placement_scale"] = placement_scale
    return kw


@dataclass(frozen=True)
class EnvSpec:
    """What an episode env is built from: the task id, its EnvConfig and the task's options."""

    task: str
    config: object  # tasks.env.EnvConfig (not imported here: see the module docstring)
    task_kwargs: dict = field(default_factory=dict)

    def make(self, sensor_config=None):
        """The env (tasks.env.TacsimEnv). `sensor_config`: the run's nominal sensor, already resolved
        (None: resolved by the env from config.sensor)."""
        from tasks.env import TacsimEnv
        return TacsimEnv(self.task, self.config, sensor_config=sensor_config, **self.task_kwargs)


def env_spec(task: str, dr: tuple[str, ...] = (), placement_scale: float = 1.0, *,
             camera_size: int = DEFAULT_CAMERA_SIZE, views: tuple[str, ...] | None = None, cameras: bool | None = None,
             tactile: bool = True, tactile_scale: float = 1.0, sensor: str | None = None) -> EnvSpec:
    """The env an episode of `task` runs in, for a command with these choices.

    Args:
        task: a registered task id.
        dr, placement_scale: as for `task_options` (clearance levels when physics is drawn; the placement spread).
        camera_size, views, cameras, tactile, tactile_scale, sensor: as for `tasks.env.EnvConfig.square`.

    Raises:
        ValueError: a size, scale or view the env refuses.
    """
    from tasks.env import EnvConfig
    config = EnvConfig.square(camera_size, views, cameras=cameras, tactile=tactile, tactile_scale=tactile_scale,
                              sensor=sensor)
    return EnvSpec(task, config, task_options(task, dr, placement_scale))
