"""A held part in free space (tasks.held_part): the gel's feedback keeps the part and its imprint steady."""

import numpy as np
import pytest

from tasks.held_part import held_part_trace


@pytest.mark.parametrize("seed", [0, 1])
def test_a_held_peg_keeps_its_imprint_in_free_space(seed):
    """The feedback must not shake a part the gripper holds still. PegInHole's peg lies on the gel as
    a line contact on two PyBullet points at the end of the grasp; a manifold rebuild on each
    stiffness change restarted it on one, and Bullet adds no point to a contact that does not move:
    seed 0's peg sank to 1.06 mm at one end, the imprint read 53 N at the same 20 N grip and the
    feedback chased it (free-space force 28.6 N, sd 13.6 N); seed 1's turned 0.95 deg in the hand
    (sd 0.89 N). With the constant penalty: sd 0.10 / 0.12 N, 0.12 / 0.07 deg. Now: sd 0.09 / 0.12 N."""
    r = held_part_trace("PegInHole", seed, "foundation")
    assert len(r["model_n"]) >= 10
    assert np.std(r["model_n"]) < 0.3, r["model_n"]
    assert min(r["points"]) == max(r["points"]) == 2, r["points"]
    assert max(r["turn_deg"]) < 0.2 and max(r["slip_mm"]) < 0.15, (max(r["turn_deg"]), max(r["slip_mm"]))
    # and consistent: the engine's force is the model's within the dead band (penalty: 17.0 vs 20.0 N)
    assert r["engine_n"][-1] == pytest.approx(r["model_n"][-1], rel=0.06)
