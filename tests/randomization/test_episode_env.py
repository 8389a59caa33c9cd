"""The episode seam (issue 34): one rule for an episode env's task options and EnvConfig."""

import pytest

from randomization.episode_env import env_spec, task_options
from tacsim.view_cameras import DEFAULT_CAMERA_SIZE, check_camera_size
from tasks.base import TASKS
from tasks.env import CAMERA_VIEWS, EnvConfig


def test_clearance_levels_only_under_physics_dr_and_only_where_the_task_has_them():
    for task, cls in TASKS.items():
        want = {"clearance_levels": True} if getattr(cls, "supports_clearance", False) else {}
        assert task_options(task, ("physics", "visual")) == want
        assert task_options(task, ("visual", "tactile")) == {}
    assert any(getattr(c, "supports_clearance", False) for c in TASKS.values())


def test_the_placement_scale_is_passed_only_when_it_is_not_the_tasks_default():
    assert task_options("tacsim/PegTransfer-v0", (), 1.0) == {}
    assert task_options("tacsim/PegTransfer-v0", (), 0.5) == {"placement_scale": 0.5}


def test_the_env_config_rule():
    spec = env_spec("tacsim/PegInHole-v0")
    assert spec.config == EnvConfig() and spec.config.camera_height == DEFAULT_CAMERA_SIZE and spec.task_kwargs == {}
    # No views: no cameras, the image keys (all three) hold zeros, as the eval's vision-free policies run.
    assert env_spec("tacsim/PegInHole-v0", views=()).config == EnvConfig(cameras=False)
    assert env_spec("tacsim/PegInHole-v0", views=("wrist",), camera_size=48).config == EnvConfig(
        camera_height=48, camera_width=48, camera_views=("wrist",))
    assert EnvConfig.square(cameras=False).camera_views == CAMERA_VIEWS


def test_one_camera_size_message():
    with pytest.raises(ValueError, match=r"^--camera-size must be an integer in \[8, 2048\] pixels, got 4$"):
        check_camera_size(4, "--camera-size")
    with pytest.raises(ValueError, match=r"^EnvConfig.camera_width must be an integer in \[8, 2048\] pixels, got True$"):
        EnvConfig(camera_width=True)


def test_start_episode_applies_the_draw_then_lists_what_the_task_applied():
    """The factory's and the evaluator's reset into a draw: with a scene randomizer its values are applied
    first; without one (the evaluator's suites without DR) only the reset options carry the draw."""
    from types import SimpleNamespace

    from randomization.episode_env import start_episode

    class Env:
        robot = SimpleNamespace(sensor=None)
        sensor_config = None

        def __init__(self):
            self.task = SimpleNamespace(applied_randomization=[])
            self.resets = []

        def reset(self, seed, options):
            self.resets.append((seed, options))
            self.task.applied_randomization = ["target"]
            return {"obs": 1}, {"phase": "approach"}

    class Randomizer:
        def apply(self, values):
            return ["visual"]

    draw = SimpleNamespace(env_seed=7, values={"visual": {"x": 1}, "target": {"dx": 0.01}})
    env = Env()
    obs, info, applied = start_episode(env, draw, Randomizer())
    assert env.resets == [(7, {"randomization": draw.values})] and applied == ["visual", "target"]
    env = Env()
    assert start_episode(env, draw)[2] == ["target"] and env.resets == [(7, {"randomization": draw.values})]
