"""Success tests (tasks/outcome.py, issue 29): a success is the robot's, a drop is a drop, PegTransfer's
target can be seen and its expert lifts clear first, and each task has its own evaluation limit.

Physics only (touch and cameras off: the gel contact the drop test reads is PyBullet's, the same with the
sensor on), except the one test that looks at PegTransfer's red post.
"""

import numpy as np
import pytest

from tacsim.transforms import Pose
from tasks.base import DOWN, MAX_STEPS, TASKS, set_asset_pose
from tasks.env import EnvConfig, TacsimEnv
from tasks.outcome import DROPPED_STEPS, HOLD_STEPS, failure_reason

PHYSICS = EnvConfig(camera_height=32, camera_width=32, cameras=False, tactile=False)
OPEN = np.array([0, 0, 0, 0, 0, 0, 1.0], np.float32)


def _hand_away_open(task) -> None:
    """The hand 25 cm above the target, open: it touches nothing."""
    task.robot.reset(tcp_pose=Pose.from_rotation(task.target_frame().p + [0.0, 0.0, 0.25], DOWN))


def test_a_peg_let_go_above_the_hole_falls_in_and_is_a_drop_not_a_success():
    """The peg sits 5 mm into the hole with the hand away: gravity seats it, the task's own test says
    success, and the env says dropped_part (ending the episode), as the paper counts it."""
    env = TacsimEnv("PegInHole", PHYSICS)
    try:
        env.reset(seed=0)
        task = env.task
        _hand_away_open(task)
        # Out of the hand for HOLD_STEPS steps first (on the table beside the board), then into the hole's mouth.
        set_asset_pose(env.world, task.part_body, task.part_asset, task.target_frame() * Pose([0.0, 0.15, 0.02]))
        for _ in range(HOLD_STEPS):
            env.step(OPEN)
        set_asset_pose(env.world, task.part_body, task.part_asset, task.target_frame() * Pose([0.0, 0.0, -0.005]))
        touching = []
        for step in range(60):
            _, _, terminated, _, info = env.step(OPEN)
            touching.append(info["gel_contact"])
            if terminated:
                break
        assert task.evaluate()["success"], "the peg did not fall in: the test's set-up is wrong"
        assert terminated and not info["success"] and info["dropped_part"]
        assert info["phase"] != "success" and not any(touching)
        assert failure_reason(info, touching) == "dropped_part"
    finally:
        env.close()


def test_failure_reason_names_a_drop_that_finished_the_task():
    info = {"success": False, "dropped_part": True}
    assert failure_reason(info, [False] * 3) == "dropped_part"
    assert failure_reason({"success": False}, [True] * DROPPED_STEPS) == "timeout"
    assert failure_reason({"success": True, "dropped_part": False}, [True]) is None
    assert 1 <= HOLD_STEPS < DROPPED_STEPS


@pytest.fixture(scope="module")
def transfer():
    env = TacsimEnv("PegTransfer", PHYSICS)
    yield env
    env.close()


def test_a_ring_let_go_elsewhere_that_lands_on_the_target_post_is_dropped(transfer):
    """PegTransfer's `released` is the protocol's release (let go while threaded on the target post), not
    "the gripper does not touch the ring": a ring that left the hand anywhere else is a drop, seated or not."""
    env, task = transfer, transfer.task
    env.reset(seed=0)
    _hand_away_open(task)  # the ring left the hand at its source post
    set_asset_pose(env.world, task.part_body, task.part_asset, task.target_frame() * Pose([0.0, 0.0, -task.depth_m]))
    touching = []
    for _ in range(DROPPED_STEPS):
        _, _, terminated, _, info = env.step(OPEN)
        touching.append(info["gel_contact"])
    assert info["aligned"] and info["insertion_depth_mm"] > (task.depth_m - task.seat_tolerance_m) * 1000
    assert not info["released"] and not info["success"] and not terminated
    assert failure_reason(info, touching) == "dropped_part"


def test_the_transfer_expert_lifts_straight_up_and_waits_before_it_moves(transfer):
    """The ring rises clear of its post (underside >= 15 mm above the post top) with its axis within 2 mm of
    where it started (the ring shifts about 1 mm in the hand as it rises) over at least 10 steps before any
    sideways move, so a policy that copies the timing a little early does not drag the ring off its post
    (measured, seeds 0-3: 12 steps; before issue 29, 7-8)."""
    env, task = transfer, transfer.task
    obs, info = env.reset(seed=3)
    expert = env.expert()
    start = task.part_pose().p.copy()
    board_top = (task.board_pose * Pose([0, 0, task.top_z])).p[2]
    post_top = board_top + task.depth_m
    still = 0
    for _ in range(40):
        obs, _, _, _, info = env.step(expert.act(obs, info))
        p = task.part_pose().p
        if np.linalg.norm(p[:2] - start[:2]) > 2e-3:
            break
        still += 1
    ring_bottom = p[2]  # the ring's asset origin is its underside
    assert still >= 10, f"the ring moved sideways after {still} steps"
    assert ring_bottom > post_top + 0.015 - 0.003


def test_the_target_post_is_red_in_the_images_and_named_in_the_instruction():
    env = TacsimEnv("PegTransfer", EnvConfig(camera_height=64, camera_width=64, tactile=False))
    try:
        obs, info = env.reset(seed=1)
        assert "red post" in obs["task"]
        marker = env.world.markers["target_post"]
        assert np.allclose(np.asarray(marker.pose.p)[:2], env.task.target_frame().p[:2], atol=1e-6)
        rgb = obs["observation.images.side"].astype(int)
        red = (rgb[..., 0] > 120) & (rgb[..., 1] < 70) & (rgb[..., 2] < 70)
        assert red.sum() >= 2, "the side camera sees no red target post"
        # Another draw, another target: the marker follows it.
        env.reset(seed=2)
        assert np.allclose(np.asarray(marker.pose.p)[:2], env.task.target_frame().p[:2], atol=1e-6)
    finally:
        env.close()


@pytest.mark.parametrize("env_id", sorted(TASKS))
def test_each_task_has_its_own_evaluation_limit(env_id):
    """Twice the expert's p95 length (tasks/base.py), so a policy slower than the expert still has time, and not
    one value for all tasks (the lightbulb's 600 steps were half of every table's evaluation time)."""
    limit = TASKS[env_id].eval_max_steps
    assert isinstance(limit, int) and limit % 10 == 0 and 0.5 * MAX_STEPS[env_id] <= limit <= 2 * MAX_STEPS[env_id]


def test_the_evaluator_gives_each_task_its_own_limit(tmp_path, monkeypatch):
    from policy.eval import policies
    from policy.eval.config import EvalConfig
    from policy.eval.records import read_records
    from policy.eval.runner import run_eval
    from tests.policy.eval.doubles import FixedChunkPolicy
    monkeypatch.setattr(policies, "load_policy", lambda spec: FixedChunkPolicy(views=("wrist",), camera_size=32))
    monkeypatch.setattr(TASKS["tacsim/PegTransfer-v0"], "eval_max_steps", 4)  # short, and not the registered 250
    run_eval(EvalConfig(policy="double", tasks=("PegTransfer",), episodes=1, out=str(tmp_path / "e")), progress=False)
    (rec,) = read_records(tmp_path / "e" / "episodes.jsonl")
    assert rec["max_steps"] == 4 and rec["steps"] == 4 and rec["failure"] == "timeout" and rec["success_test"] == 2


def test_a_part_is_lost_only_after_the_gel_held_it_and_then_stayed_off_it():
    from tasks.outcome import part_lost
    held, off = [True] * 5, [False] * 20
    assert part_lost(held + off, 20)
    assert not part_lost(held + off[:-1], 20)  # one step short
    assert not part_lost(held + off[:10] + [True] + off, 21)  # the gap restarts at the touch
    assert not part_lost(off + off, 20)  # never held: a task without a held part at the start is not a drop
    assert not part_lost(held + off, 20, released=True)  # PegTransfer let go of its ring on purpose
    with pytest.raises(ValueError, match="at least DROPPED_STEPS"):
        part_lost(held + off, DROPPED_STEPS - 1)
    # A lost tail is one failure_reason calls dropped_part.
    assert failure_reason({"success": False, "unstable": False}, held + off) == "dropped_part"


@pytest.mark.parametrize("env_id", sorted(TASKS))
def test_each_task_says_when_its_part_is_lost(env_id):
    """At least DROPPED_STEPS, a multiple of 10; only the lightbulb, whose expert lets go to regrasp, waits longer
    than a second (tasks.base.Task.lost_part_steps)."""
    lost = TASKS[env_id].lost_part_steps
    assert lost >= DROPPED_STEPS and lost % 10 == 0
    assert (lost > 20) == (env_id == "tacsim/LightbulbScrewing-v0")


def test_a_task_without_a_lost_part_count_is_refused():
    from tasks.base import Task, register_task

    class Impatient(Task):
        eval_max_steps = 100
        lost_part_steps = DROPPED_STEPS - 1
    with pytest.raises(ValueError, match="lost_part_steps must be an integer >= 10"):
        register_task("tacsim/Impatient-v0", 50)(Impatient)
    assert "tacsim/Impatient-v0" not in TASKS
