"""The episode seam (issue 34): a command's choices -> the env its episodes run in.

`env_spec` is the one place that turns (task, randomization groups, placement scale, camera size and views,
touch) into the task's options and the `tasks.env.EnvConfig`; the data factory (`make_env`), `tacsim eval`
(`policy.eval.runner`), `tacsim rollout`, `dataset rerender` and the benches that build envs as they do all
call it, so an episode of one of them is an episode of the others. `start_episode` resets an env into an
episode's draw (the factory, the evaluator; `tacsim rollout` applies `apply_draw` through its own reset), and
`tasks.step_facts.StepFacts` is what each of them keeps from the env's info per observation. Heavy imports stay
inside the functions (CLI parsers import this).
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


def apply_draw(env, draw, scene_randomizer) -> tuple[dict, list[str]]:
    """Apply what the factory itself can (tactile sensor, visual and physical randomization) and
    return the reset options that carry the rest of the draw (perturbations, clearance) to the task,
    plus the names of what was applied here."""
    from randomization.sensor_dr import randomized_sensor_config
    applied = scene_randomizer.apply(draw.values)
    sensor = env.robot.sensor
    base = env.sensor_config
    if sensor is not None and base is not None:
        sensor.set_config(randomized_sensor_config(base, draw.values.get("tactile")))
        if draw.values.get("tactile"):
            applied.append("tactile")
    return {"randomization": draw.values}, applied


def start_episode(env, draw, scene_randomizer=None) -> tuple[dict, dict, list[str]]:
    """Reset `env` into one episode's draw (randomization.sampling.EpisodeDraw): returns (obs, info, applied).

    With a scene randomizer (randomization.scene_dr.SceneRandomizer) the draw's sensor, visual and physical
    values are applied first (`apply_draw`); without one (the evaluator's suites without DR) the task applies
    what it can from the reset options alone. `applied` names what was applied, the task's own (perturbations,
    clearance) last.
    """
    if scene_randomizer is not None:
        options, applied = apply_draw(env, draw, scene_randomizer)
    else:  # perturbations only: the task applies them from the reset options
        options, applied = {"randomization": draw.values}, []
    obs, info = env.reset(seed=draw.env_seed, options=options)
    return obs, info, list(applied) + list(getattr(env.task, "applied_randomization", []))
