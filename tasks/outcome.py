"""Why an episode failed, from what the env reported: one vocabulary for the factory and the evaluator.

Success is achieved by the robot (docs/tasks.md "Success tests"): an insertion, screw-in or wipe that
completes after the hand let the part go (gravity finished it) is the failure ``dropped_part``, not a
success. The env applies that test (``tasks.env.TacsimEnv``) with ``HOLD_STEPS``; PegTransfer, whose
protocol lets go of the ring, instead says whether the release was its own (``released``).
"""

from __future__ import annotations

# A held part counts as dropped when the gel has touched nothing for this many final steps (the
# lightbulb expert opens the hand for a few steps to regrasp; a drop stays a drop).
DROPPED_STEPS = 10

# A success counts only if the gel touched something within the last HOLD_STEPS control steps, the success
# step included (0.15 s at 20 Hz). Measured: a peg let go above the hole falls in within 2-3 steps (seed 0's
# `dp` PegInHole episode 3: open at step 1, seated at step 3), while the experts hold the part through the
# success step (BENCHMARKS.md "Expert success tests").
HOLD_STEPS = 3

# The success test's version, stored with every evaluation and factory summary: records without it (or with
# another) were judged by an older test, and `tacsim experiment report` does not pool them with new ones.
# 1: success as the task evaluated it; 2: drops that finish the task are dropped_part (HOLD_STEPS), PegTransfer
# releases only on the target post, the target post is red and named.
SUCCESS_TEST_VERSION = 2

FAILURE_REASONS = ("unstable", "force_limit", "dropped_part", "timeout")


def part_lost(touching: list[bool], steps: int, released: bool = False) -> bool:
    """Whether the held part is lost: the gel touched it, then touched nothing for the last ``steps`` steps, and
    the task did not release it itself (PegTransfer's ``released``). An evaluation may end the episode there
    (``policy.eval.EvalConfig.end_lost_part``): its failure is then dropped_part, as ``failure_reason`` says of
    any such tail (``steps`` is at least DROPPED_STEPS), and the steps it saves are ones no policy has come
    back from in the records (``tasks.base.Task.lost_part_steps`` says how each task's count was chosen).

    Args:
        touching: per observation so far, the reset's first, whether the gel touched anything (info["gel_contact"]):
            an episode starts with the part in the hand, so a hand opened at the first step loses it too.
        steps: the task's ``lost_part_steps``.
        released: the task let go of the part by its own protocol.
    """
    if steps < DROPPED_STEPS:
        raise ValueError(f"a part is lost after at least DROPPED_STEPS = {DROPPED_STEPS} steps off the gel, got {steps}")
    if released or len(touching) <= steps:
        return False
    return not any(touching[-steps:]) and any(touching[:-steps])


def failure_reason(info: dict, touching: list[bool]) -> str | None:
    """None on success, else the first that applies: unstable (the arm blew up), force_limit (plate
    wiping pressed above its limit), dropped_part (the task completed after the hand let the part go, or
    the gel touched nothing for the last DROPPED_STEPS steps and the task did not release the part
    itself), timeout (the step limit was reached).

    Args:
        info: the env's info after the episode's last step.
        touching: per step, whether the gel touched anything (info["gel_contact"]).
    """
    if info["success"]:
        return None
    if info.get("unstable"):
        return "unstable"
    if info.get("force_limit_exceeded"):
        return "force_limit"
    if info.get("dropped_part"):
        return "dropped_part"
    tail = touching[-DROPPED_STEPS:]
    if len(tail) == DROPPED_STEPS and not any(tail) and not info.get("released", False):
        return "dropped_part"
    return "timeout"
