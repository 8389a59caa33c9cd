"""ACT-style temporal ensembling (policy.eval.ensemble) and `tacsim eval --ensemble`."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from policy.eval import EvalConfig, run_eval
from policy.eval.ensemble import TemporalEnsemble
from policy.eval.records import read_records


def chunk(x0, h=4, yaw_deg=0.0, bit=-1.0):
    t = np.zeros((h, 7))
    t[:, 0] = x0 + np.arange(h)
    t[:, 3:6] = Rotation.from_euler("z", yaw_deg, degrees=True).as_rotvec()
    t[:, 6] = bit
    return t


def test_the_step_target_is_the_weighted_mean_of_every_chunk_that_covers_it():
    e = TemporalEnsemble(horizon=4, decay=0.0)
    e.add(0, chunk(0.0))           # predicts x = 0, 1, 2, 3 for steps 0..3
    assert e.target(0)[0] == 0.0
    e.add(1, chunk(10.0))          # predicts 10, 11, ... for steps 1..4
    assert e.target(1)[0] == pytest.approx((1.0 + 10.0) / 2)
    e.add(2, chunk(20.0))
    assert e.target(2)[0] == pytest.approx((2.0 + 11.0 + 20.0) / 3)
    # Weights exp(-m i) with i = 0 the oldest: a large decay keeps the oldest plan in charge.
    old = TemporalEnsemble(horizon=4, decay=50.0)
    old.add(0, chunk(0.0))
    old.add(1, chunk(10.0))
    assert old.target(1)[0] == pytest.approx(1.0, abs=1e-9)


def test_a_chunk_stops_counting_after_its_horizon():
    e = TemporalEnsemble(horizon=2, decay=0.0)
    e.add(0, chunk(0.0, h=4))      # only its first 2 entries count (steps 0, 1)
    e.add(1, chunk(10.0, h=4))
    e.add(2, chunk(20.0, h=4))
    assert e.target(2)[0] == pytest.approx((11.0 + 20.0) / 2)


def test_rotations_average_on_the_sphere_and_the_gripper_is_the_newest_bit():
    e = TemporalEnsemble(horizon=4, decay=0.0)
    e.add(0, chunk(0.0, yaw_deg=170.0, bit=-1.0))
    e.add(1, chunk(0.0, yaw_deg=-170.0, bit=1.0))
    t = e.target(1)
    # The mean of +-170 deg about z is 180 deg (not 0, which averaging rotation vectors would give).
    assert abs(abs(Rotation.from_rotvec(t[3:6]).as_euler("zyx", degrees=True)[0]) - 180.0) < 1e-6
    assert t[6] == 1.0


@pytest.mark.parametrize("kw,match", [({"horizon": 0, "decay": 0.0}, "horizon"),
                                      ({"horizon": 4, "decay": -1.0}, "decay"),
                                      ({"horizon": 4, "decay": float("nan")}, "decay")])
def test_bad_settings(kw, match):
    with pytest.raises(ValueError, match=match):
        TemporalEnsemble(**kw)


def test_a_step_no_chunk_covers_is_an_error():
    e = TemporalEnsemble(horizon=4, decay=0.0)
    with pytest.raises(ValueError, match="no chunk covers step 0"):
        e.target(0)
    e.add(0, chunk(0.0))
    with pytest.raises(ValueError, match="no chunk covers step 5"):
        e.target(5)


def test_eval_ensemble_queries_every_step_and_executes_the_mean(monkeypatch, tmp_path):
    from policy.eval import policies
    from tests.policy.eval.doubles import TargetChunkPolicy
    made = []

    def fake_load(spec):
        made.append(TargetChunkPolicy(horizon=4, n_action_steps=4, keep_obs=True))
        return made[-1]
    monkeypatch.setattr(policies, "load_policy", fake_load)
    out = tmp_path / "ens"
    run_eval(EvalConfig(policy="double", tasks=("PegInHole",), episodes=1, out=str(out), max_steps=8, ensemble=0.0),
             progress=False)
    rec = read_records(out / "episodes.jsonl")[0]
    pol = made[-1]
    assert [c["step"] for c in rec["chunks"]] == list(range(8)) and rec["execute"] == 1
    assert [c[0] for c in pol.calls[1:]] == ["act"] * 8
    # The controller target after step t is the mean of the x the overlapping chunks predicted for t.
    ref = TemporalEnsemble(horizon=4, decay=0.0)
    for t in range(7):
        ref.add(t, pol.chunks[t])
        seen = pol.seen[t + 1]["observation.controller_target"]
        assert seen[0] == pytest.approx(ref.target(t)[0], abs=1e-6), t


def test_ensemble_refusals(tmp_path):
    with pytest.raises(ValueError, match="--ensemble queries the policy at every step: drop --execute"):
        EvalConfig(policy="expert", tasks=("PegInHole",), episodes=1, out=str(tmp_path / "a"), ensemble=0.01, execute=2)
    with pytest.raises(ValueError, match="--ensemble must be a number >= 0"):
        EvalConfig(policy="expert", tasks=("PegInHole",), episodes=1, out=str(tmp_path / "a"), ensemble=-1.0)
    with pytest.raises(ValueError, match="--ensemble averages controller targets, and expert predicts env actions"):
        run_eval(EvalConfig(policy="expert", tasks=("PegInHole",), episodes=1, out=str(tmp_path / "b"), ensemble=0.01),
                 progress=False)
    assert not (tmp_path / "b").exists()
