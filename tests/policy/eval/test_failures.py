"""The failure reasons in the records: the classification alone, and a real drop in closed loop."""

from policy.eval import EvalConfig, run_eval
from policy.eval.records import read_records
from tasks.outcome import DROPPED_STEPS, failure_reason

OK = {"success": False, "unstable": False}


def test_classification_order():
    assert failure_reason({**OK, "success": True}, [False] * 20) is None
    assert failure_reason({**OK, "unstable": True, "force_limit_exceeded": True}, [False] * 20) == "unstable"
    assert failure_reason({**OK, "force_limit_exceeded": True}, [False] * 20) == "force_limit"
    assert failure_reason(OK, [True] * 5 + [False] * DROPPED_STEPS) == "dropped_part"
    # A short loss of contact (the lightbulb's regrasp) is not a drop; a released part is not dropped.
    assert failure_reason(OK, [False] * (DROPPED_STEPS - 1) + [True]) == "timeout"
    assert failure_reason({**OK, "released": True}, [False] * 20) == "timeout"
    assert failure_reason(OK, [False] * (DROPPED_STEPS - 1)) == "timeout"


def test_an_opened_hand_drops_the_part(tmp_path):
    out = tmp_path / "drop"
    run_eval(EvalConfig(policy="tests.policy.eval.doubles:open_hand", tasks=("PegInHole",), episodes=1, out=str(out),
                        max_steps=30), progress=False)
    rec = read_records(out / "episodes.jsonl")[0]
    assert rec["failure"] == "dropped_part" and not rec["success"]
    assert rec["gel_force_per_step"][0] > 0.5 and rec["gel_force_per_step"][-1] == 0.0


def test_end_lost_part_ends_a_dropped_episode_where_the_part_was_lost(tmp_path):
    """The same episode with and without --end-lost-part: identical up to the lost point, then over there as
    dropped_part (tasks.outcome.part_lost: the gel off the part for PegInHole's 20 steps)."""
    from tasks.base import TASKS
    recs = {}
    for end in (False, True):
        out = tmp_path / f"end{end}"
        run_eval(EvalConfig(policy="tests.policy.eval.doubles:open_hand", tasks=("PegInHole",), episodes=1,
                            out=str(out), max_steps=60, end_lost_part=end), progress=False)
        recs[end] = read_records(out / "episodes.jsonl")[0]
    full, cut = recs[False], recs[True]
    lost = TASKS["tacsim/PegInHole-v0"].lost_part_steps
    assert full["steps"] == 60 and "lost_part_steps" not in full
    touching = [f > 0 for f in full["gel_force_per_step"]]  # observations 0..N: held at the reset
    last_touch = max(i for i, t in enumerate(touching) if t)
    assert touching[0] and cut["steps"] == last_touch + lost < 60 and cut["lost_part_steps"] == lost
    from experiments.run_details import lost_part_step
    assert lost_part_step(full["gel_force_per_step"], lost) == cut["steps"]  # the records' reading agrees
    assert cut["failure"] == full["failure"] == "dropped_part" and not cut["success"]
    assert cut["gel_force_per_step"] == full["gel_force_per_step"][:cut["steps"] + 1]
    # Another command: a folder of one is not resumed as the other.
    import pytest
    with pytest.raises(Exception, match="end_lost_part"):
        run_eval(EvalConfig(policy="tests.policy.eval.doubles:open_hand", tasks=("PegInHole",), episodes=1,
                            out=str(tmp_path / "endFalse"), max_steps=60, end_lost_part=True), progress=False)
