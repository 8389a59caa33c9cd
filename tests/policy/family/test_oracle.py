"""Oracle checks of the policy data path (policy.family.oracle): the scripted expert's own labels, sent through the
normalisation, the float32 chunk, the de-normalisation, ``from_policy_pose``, the gripper snap and the evaluator's
target -> action conversion, succeed where the expert does; a path with a wrong sign in a conversion does not.

One PegInHole draw (eval seed 7000, episode 0: the expert inserts in 25 steps, free space then the hole), cameras
off, tactile 0.25, H 16 / 8 executed, as ``bench/bench_policy.py oracle`` runs ten draws of every task."""

import numpy as np
import pytest

from policy.eval import EvalConfig, runner
from policy.eval.policies import ScriptedExpert
from policy.family import action_space as A
from policy.family import oracle as O
from randomization.suites import load_suite

PEG = "tacsim/PegInHole-v0"
SEED, EPISODE = 7000, 0


@pytest.fixture(scope="module")
def peg():
    """The evaluator's env for PEG, the expert's episode on the draw, and an oracle policy whose stats are the
    labels of that very episode (so the normalisation's clip never bites: a draw outside the stats' range is a
    different question, see ``bench/bench_policy.py oracle``)."""
    pol = O.OraclePolicy(horizon=16, n_action_steps=8, tactile_scale=0.25)
    plan, _ = runner.plan_eval(EvalConfig(policy="expert", tasks=(PEG,), episodes=EPISODE + 1, out="unused", seed=SEED))
    plan["requirements"] = runner._req_dict(pol.requirements)
    suite = load_suite("nominal")
    env, rnd = runner._worker_env(PEG, plan["requirements"], False, suite)
    try:
        expert = runner.run_episode(env, rnd, ScriptedExpert(), plan, suite, PEG, EPISODE)
        rec = O.record_expert(env, expert["env_seed"], {"randomization": {}})
        assert rec.success == expert["success"] and len(rec) == expert["steps"]
        pol.stats[PEG] = O.label_stats([rec])
        # The oracle's episodes get twice the expert's steps: a path that works finishes well inside that.
        oracle_plan = {**plan, "policy_name": pol.name, "execute": 8,
                       "config": {**plan["config"], "max_steps": 2 * expert["steps"]}}

        def run():
            return runner.run_episode(env, rnd, pol, oracle_plan, suite, PEG, EPISODE)

        yield expert, run, pol, env
    finally:
        pol.close()
        runner.close_worker_envs()


def test_expert_labels_through_the_policy_path_succeed_as_the_expert_does(peg):
    expert, run, pol, _ = peg
    assert expert["success"], "the expert should insert on this draw (pick another if the task changed)"
    rec = run()
    assert rec["success"] and rec["steps"] <= expert["steps"] + 8, (rec["steps"], expert["steps"], rec["failure"])
    chunks = rec["chunks"]
    assert [c["step"] for c in chunks] == list(range(0, rec["steps"], 8))  # one query per 8 executed targets
    # The float32 round trip keeps every executed target to well under a micrometre and a microradian.
    assert all(c["clipped"] == 0 and c["round_trip_um"] < 0.1 and c["round_trip_urad"] < 1.0 for c in chunks), chunks
    # Each query replays the episode's executed actions in the shadow, then looks up to 16 steps ahead.
    assert pol.shadow_steps == sum(c["shadow_steps"] for c in chunks)
    assert all(1 <= c["shadow_steps"] - c["step"] <= 16 for c in chunks), chunks


def _flip_rotation(env_action):
    def broken(desired, current, bit, config=None):
        a = env_action(desired, current, bit, config)
        a[..., 3:6] *= -1.0
        return a
    return broken


def _flip_gripper(env_action):
    def broken(desired, current, bit, config=None):
        a = env_action(desired, current, bit, config)
        a[..., 6] *= -1.0
        return a
    return broken


def _columns_swapped(from_policy_pose):
    def broken(pose):  # the 6-D rotation's two columns read in the wrong order
        p = np.array(pose, np.float64)
        p[..., 3:9] = np.concatenate([p[..., 6:9], p[..., 3:6]], axis=-1)
        return from_policy_pose(p)
    return broken


@pytest.mark.parametrize("name,bug", [("env_action", _flip_rotation), ("env_action", _flip_gripper),
                                      ("from_policy_pose", _columns_swapped)],
                         ids=["rotation sign in the evaluator's conversion",
                              "gripper sign in the evaluator's conversion",
                              "base-frame 6-D rotation columns swapped"])
def test_a_wrong_sign_in_the_path_fails(peg, monkeypatch, name, bug):
    """The evaluator imports env_action from the module at each episode and the oracle calls from_policy_pose
    through it, so a bug patched into the module is in the path."""
    expert, run, _, _ = peg
    monkeypatch.setattr(A, name, bug(getattr(A, name)))
    rec = run()
    assert not rec["success"], rec["failure"]


def test_the_shadow_refuses_an_episode_it_cannot_reproduce(peg):
    """An action the shadow did not see (stepped past the logged step) leaves it elsewhere: the next query says so
    instead of planning from the wrong state."""
    _, _, pol, env = peg
    obs, info = env.reset(seed=1234, options={"randomization": {}})
    pol.reset(0)
    pol.attach(env)
    pol.act(obs)
    for _ in range(3):
        obs, *_ = type(env).step(env, np.zeros(7, np.float32) + np.float32([0.5, 0, 0, 0, 0, 0, -1]))
    with pytest.raises(O.ShadowDivergedError, match="not where the episode is"):
        pol.act(obs)
    pol.reset(0)
    assert "step" not in vars(env)  # reset unwraps the env's step


def test_oracle_replay_through_the_interface_succeeds_as_the_expert_did():
    """PegInHole, physics only, one expert episode on one seed.

    Open loop (replay_through_interface: H = 16 target chunks re-planned every 8 steps, the gripper snapped): frame
    "base" commands the recorded controller targets to 1 um for the whole episode; frame "tcp", through the
    per-episode q01/q99 normalisation (exact on the constant gripper), reproduces them over its first two chunks
    (free space; past contact a replay's path is chaotic, see its docstring, so its success is not asserted).
    Closed loop (expert_through_interface, no error): the expert driving the env through the new interface
    succeeds as it did through the env's own actions."""
    import tasks

    env = tasks.make("PegInHole", tasks.EnvConfig(cameras=False, tactile=False))
    try:
        rec = O.record_expert(env, seed=6000)
        assert rec.success, "the expert should succeed on this seed (pick another if the task changed)"
        base = O.replay_through_interface(env, rec, A.ActionSpaceConfig(frame="base"), chunk=16, execute=8)
        stats = A.quantile_stats(rec.chunks(16, "tcp"))
        tcp = O.replay_through_interface(env, rec, A.ActionSpaceConfig(frame="tcp"), chunk=16, execute=8, stats=stats,
                                         max_steps=16)
        closed = O.expert_through_interface(env, 6000, "new")
    finally:
        env.close()
    assert base["steps"] == len(rec) and base["first_divergence_step"] is None, base
    assert tcp["steps"] == 16 and tcp["first_divergence_step"] is None and tcp["max_tcp_error_mm"] < 1e-3, tcp
    assert tcp["norm_clipped"] == 0 and tcp["norm_max_error"] < 1e-12, tcp
    assert stats[0][6] == stats[1][6] == 0.0 and base["gripper_changes"] == tcp["gripper_changes"] == 0
    assert closed["success"] == rec.success and closed["max_hidden_error_mm"] < 1e-3, closed
