"""What every episode runner keeps from the env's info (tasks.step_facts, issue 34's episode seam)."""

from tasks.outcome import DROPPED_STEPS
from tasks.step_facts import ENV_CONTACT_N, StepFacts


def _info(phase="approach", ft=0.0, gel=0.0, touching=True, success=False, **kw):
    return {"phase": phase, "phase_index": {"approach": 0, "alignment": 1, "interaction": 2}[phase],
            "ft_force_n": ft, "tactile_normal_force_n": gel, "tactile_in_contact": gel > 0, "gel_contact": touching,
            "success": success, "unstable": False, "dropped_part": False, **kw}


def test_facts_cover_every_observation_and_touching_every_step():
    f = StepFacts(_info(lateral_error_mm=3.0))
    f.add(_info("alignment", ft=ENV_CONTACT_N, gel=1.5, lateral_error_mm=1.0))
    f.add(_info("interaction", ft=ENV_CONTACT_N + 0.01, gel=2.0, touching=False))
    assert f.phase == ["approach", "alignment", "interaction"] and f.phase_index == [0, 1, 2]
    # The held part on the world: strictly above the resting-contact jitter.
    assert f.env_contact == [False, False, True]
    assert f.tactile_in_contact == [False, True, True] and f.gel_force_n == [0.0, 1.5, 2.0]
    assert f.touching == [True, False], "observations 1..N: the reset's contact is not a step's"
    assert f.lateral_error_mm == [3.0, 1.0, None], "a missing reading stays missing, not 0 mm"


def test_missing_force_reads_zero_and_tasks_without_lateral_keep_none():
    f = StepFacts(_info(ft=None))
    assert f.ft_force_n == [0.0] and f.lateral_error_mm is None


def test_failure_reads_the_last_info_and_the_steps_touching():
    f = StepFacts(_info())
    for _ in range(DROPPED_STEPS):
        f.add(_info("alignment", touching=False))
    assert f.failure() == "dropped_part"
    f.add(_info("interaction", success=True))
    assert f.failure() is None
    g = StepFacts(_info())
    g.add(_info("alignment"))
    assert g.failure() == "timeout"
