"""`placement_scale` narrows where a task's target sits and where the hand starts, about the centre of the
task's ranges, without changing the rest of the episode's draw (the grasp offsets keep varying).

Physics only (no cameras, no touch).
"""

from __future__ import annotations

import numpy as np
import pytest

import tasks  # noqa: F401  (registers the ids)
from tasks.base import TASKS
from tasks.env import EnvConfig, TacsimEnv

PHYSICS = EnvConfig(cameras=False, tactile=False)
# Each task's target pose attribute and the centre of its (x, y) placement range, metres.
TARGET = {
    "tacsim/LightbulbScrewing-v0": ("socket_pose", (0.50, 0.0)),
    "tacsim/PlugInsertion-v0": ("socket_pose", (0.50, 0.0)),
    "tacsim/PegInHole-v0": ("board_pose", (0.50, 0.0)),
    "tacsim/PegTransfer-v0": ("board_pose", (0.50, 0.0)),
    "tacsim/PlateWiping-v0": ("plate_pose", (0.50, 0.0)),
}


def _episode(task: str, scale: float, seeds=(3, 4)):
    """(target xy offsets from the centre, tcp start positions, grasp offsets) over `seeds`."""
    env = TacsimEnv(task, PHYSICS, **({} if scale == 1.0 else {"placement_scale": scale}))
    attr, centre = TARGET[task]
    try:
        offsets, starts, grasps = [], [], []
        for s in seeds:
            env.reset(seed=s)
            offsets.append(getattr(env.task, attr).p[:2] - np.array(centre))
            starts.append(env.robot.tcp_pose().p.copy())
            grasps.append(np.array(env.task.grasp_offsets))
        return np.array(offsets), np.array(starts), np.array(grasps)
    finally:
        env.close()


@pytest.mark.parametrize("task", sorted(TASKS))
def test_half_scale_halves_the_target_offset_and_keeps_the_grasp_draw(task):
    full, _, g_full = _episode(task, 1.0)
    half, _, g_half = _episode(task, 0.5)
    assert np.abs(full).max() > 1e-3, "the nominal draw should place the target off centre"
    np.testing.assert_allclose(half, 0.5 * full, atol=1e-9)
    # The same rng stream: the grasp offsets do not depend on the placement scale.
    np.testing.assert_allclose(g_half, g_full, atol=1e-12)


@pytest.mark.parametrize("task", ["tacsim/PegInHole-v0", "tacsim/PlateWiping-v0"])
def test_zero_scale_places_every_episode_at_the_centre(task):
    offsets, starts, grasps = _episode(task, 0.0)
    np.testing.assert_allclose(offsets, 0.0, atol=1e-9)
    # The hand starts where the centre placement puts it, up to the grasp's own depth draw (which still varies).
    assert np.abs(starts[0, :2] - starts[1, :2]).max() < 2e-3
    assert np.abs(grasps[0] - grasps[1]).max() > 1e-4


def test_a_scale_outside_zero_one_is_refused_by_name():
    from policy.eval import EvalConfig
    from randomization.factory import GenerateConfig
    with pytest.raises(ValueError, match=r"placement scale must be a number in \[0, 1\]"):
        GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=1, out="/tmp/x", placement_scale=1.5)
    with pytest.raises(ValueError, match=r"placement scale must be a number in \[0, 1\]"):
        EvalConfig(policy="expert", tasks=("PegInHole",), episodes=1, out="/tmp/x", placement_scale=-0.1)
    import pybullet
    before = [i for i in range(64) if pybullet.getConnectionInfo(i)["isConnected"]]
    with pytest.raises(ValueError, match="placement scale"):
        TacsimEnv("PegInHole", PHYSICS, placement_scale="narrow")
    # refused before a physics world was opened, so none is left behind
    assert [i for i in range(64) if pybullet.getConnectionInfo(i)["isConnected"]] == before
