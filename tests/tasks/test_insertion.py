"""The insertion expert (tasks/insertion.py): what its actions ask of the controller in contact."""

import gymnasium
import numpy as np
import pytest

import tasks  # noqa: F401  (registers the ids)
from tacsim.transforms import Pose
from tasks.env import EnvConfig

PHYSICS = EnvConfig(camera_height=32, camera_width=32, cameras=False, tactile=False)


@pytest.mark.parametrize("env_id", ["tacsim/PegInHole-v0", "tacsim/PlugInsertion-v0"])
def test_a_jammed_push_home_asks_for_a_bounded_force(env_id):
    """The push home is a force, not a depth: with the part on the board beside the hole (a jam, as a
    policy that takes a search state for an insert state makes one), the expert's insert stage keeps the
    controller target within insert_press_n / stiffness of the tcp, where a goal at the hole's bottom
    asked for the whole depth (20 mm, 30 N) and pressed the part up through the grasp."""
    env = gymnasium.make(env_id, config=PHYSICS)
    try:
        obs, info = env.reset(seed=3)
        u = env.unwrapped
        expert = u.task.make_expert(np.random.default_rng(0))
        # An estimate 4 mm off the axis (ten times the clearance): the part lands on the board, not in the hole.
        expert.estimate = u.task.target_frame() * Pose([0.004, 0.0, 0.0])
        for _ in range(200):
            if expert.stage == "spiral":
                break
            obs, _, term, trunc, info = env.step(expert.act(obs, info))
            assert not (term or trunc)
        assert expert.stage == "spiral", "the expert never reached the board"
        expert.stage = "insert"  # the wrong belief: the part is not in the hole
        robot = u.task.robot
        k = robot.config.pos_stiffness_n_per_m
        preload_mm, force = [], []
        for _ in range(25):
            obs, _, term, trunc, info = env.step(expert.act(obs, info))
            preload_mm.append((robot.tcp_pose().p[2] - robot.target.p[2]) * 1000.0)
            force.append(info["ft_force_n"])
        assert u.task.insertion_depth_m() < 1e-3, "the part found the hole: no jam to test"
        bound_mm = expert.insert_press_n / k * 1000.0
        assert max(preload_mm) <= bound_mm + 1.0, (max(preload_mm), bound_mm)
        assert np.median(force[5:]) <= 2.0 * expert.insert_press_n, force
    finally:
        env.close()
