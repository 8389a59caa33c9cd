"""A smoke-trained checkpoint through `tacsim eval`: policy.load, its requirements, chunking, the gate in
the records and the video, seeds refused where they overlap its training corpus, seeded noise."""

import pytest

import policy
from policy.eval import EvalConfig, run_eval
from policy.eval.records import read_records
from tests.policy.family.corpora import factory, feature_cache, smoke_train  # noqa: F401

PEG = "tacsim/PegInHole-v0"


@pytest.fixture(scope="module")
def checkpoint(factory, tmp_path_factory):
    root, cmp, ae = factory
    path = tmp_path_factory.mktemp("eval-policy") / "restacvla.pt"
    policy.train_policy(root, path, "restacvla", "smoke", cmp=cmp, tactile_ae=ae, train_cfg=smoke_train(4), progress=False)
    return path


def strip(recs):
    return sorted(({k: v for k, v in r.items() if k not in ("wall_s", "video")} for r in recs), key=lambda r: r["episode"])


def test_overlap_with_the_training_corpus_is_refused(checkpoint, tmp_path):
    # The corpus: seed 0, one episode of PegInHole and of PlugInsertion.
    with pytest.raises(ValueError, match=r"--seed 0 reuses 1 training episode draw.*--seed 1\b"):
        run_eval(EvalConfig(policy=str(checkpoint), tasks=("PegInHole",), episodes=1, seed=0, out=str(tmp_path / "x")),
                 progress=False)


def test_checkpoint_in_closed_loop(checkpoint, tmp_path):
    p = policy.load(str(checkpoint))
    k = p.n_action_steps
    cfg = dict(policy=str(checkpoint), tasks=("PegInHole",), episodes=2, seed=1000, max_steps=k + 2)
    a = run_eval(EvalConfig(**cfg, out=str(tmp_path / "a"), video_episodes=1), progress=False)
    recs = read_records(tmp_path / "a" / "episodes.jsonl")
    assert a["policy"] == "restacvla" and a["identity"]["policy"]["kind"] == "file"
    for r in recs:
        # One query per executed chunk: at steps 0 and K.
        assert [c["step"] for c in r["chunks"]] == [0, k] and r["steps"] == k + 2
        assert all({"gate", "sigma", "code"} <= set(c) for c in r["chunks"])
        assert all(0.0 <= c["gate"] <= 1.0 for c in r["chunks"])
    assert (tmp_path / "a" / "videos" / "PegInHole-v0_ep0000.mp4").stat().st_size > 0
    # Its sampling noise is seeded per episode: a fresh load, episodes in the other order (episode 1 alone
    # first, as another worker would run it), the same records. (Workers 2 == 1 itself is tested with the
    # expert in test_runner; spawning two torch workers here would double this test's time.)
    run_eval(EvalConfig(**{**cfg, "episodes": 1}, out=str(tmp_path / "b")), progress=False)
    from policy.eval import runner
    plan, pol = runner.plan_eval(EvalConfig(**cfg, out=str(tmp_path / "c")))
    from randomization.suites import load_suite
    suite = load_suite("nominal")
    env, rnd = runner._worker_env(PEG, plan["requirements"], False, suite)
    try:
        late = [runner.run_episode(env, rnd, pol, plan, suite, PEG, e) for e in (1, 0)]
    finally:
        runner.close_worker_envs()
    assert strip(late) == strip(recs)
    assert strip(read_records(tmp_path / "b" / "episodes.jsonl")) == strip(recs[:1])
