"""Training the policies on the synthetic corpus: frozen CMP, resume, feature cache, online normalisation, bad input."""

import numpy as np
import pytest
import torch

import policy
from policy.common.checkpoint import CheckpointError, load_checkpoint
from policy.family import config as PC
from policy.family.data import PolicyData
from policy.family.trainer import MissingCheckpointError, PolicyWorkspace, load_frozen, train_policy
from policy.pretrain.data import StreamMismatchError
from policy.pretrain.synthetic import make_synthetic_corpus
from policy.pretrain.trainer import load_cmp
from tests.policy.family.corpora import feature_cache, smoke_train, syn, wrist_config  # noqa: F401


def _train(syn, method, out, steps=8, action_space="target", **kw):
    root, cmp, ae = syn
    return train_policy(root, out, method, "smoke", cmp=cmp, tactile_ae=ae,
                        model_cfg=wrist_config(method, action_space), train_cfg=smoke_train(steps), progress=False,
                        **kw)


def test_cmp_is_unchanged_by_policy_training(syn, tmp_path):
    _, cmp, _ = syn
    before = {k: v.clone() for k, v in load_cmp(cmp).state_dict().items()}
    out = tmp_path / "p.pt"
    _train(syn, "restacvla", out)
    ck = load_checkpoint(out)
    for name in ("model", "inference_model"):
        frozen = {k[len("frozen.net."):]: v for k, v in ck[name].items() if k.startswith("frozen.net.")}
        assert frozen.keys() == before.keys()
        assert all(torch.equal(frozen[k], before[k]) for k in before), name
    assert not any(k.startswith("frozen.") for k in ck["ema"])  # never optimised, never averaged


def test_resumed_run_equals_uninterrupted(syn, tmp_path, monkeypatch):
    full, part = tmp_path / "full.pt", tmp_path / "part.pt"
    _train(syn, "restacvla", full)
    save = PolicyWorkspace.save

    def crash_after_step_4(self, path):
        save(self, path)
        if self.step == 4:
            raise KeyboardInterrupt("simulated kill")

    monkeypatch.setattr(PolicyWorkspace, "save", crash_after_step_4)
    with pytest.raises(KeyboardInterrupt):
        _train(syn, "restacvla", part)
    monkeypatch.setattr(PolicyWorkspace, "save", save)
    assert load_checkpoint(part)["step"] == 4
    m = _train(syn, "restacvla", part)
    assert m["step"] == 8
    a, b = load_checkpoint(full), load_checkpoint(part)
    for key in ("model", "ema", "inference_model"):
        assert all(torch.equal(a[key][k], b[key][k]) for k in a[key]), key


def test_feature_cache_is_hit_and_equals_recomputed(syn, tmp_path):
    root, cmp, _ = syn
    cfg = wrist_config("restacvla")
    frozen, info = load_frozen(cfg, cmp, None)
    from policy.pretrain.config import TactileNormConfig

    kw = dict(frozen=frozen, frozen_id=info["sha256"], frozen_images=(tuple(info["views"]), info["image_size"]),
              frozen_norm=PC.from_dict(TactileNormConfig, info["norm"]))
    first = PolicyData(root, cfg, **kw)
    again = PolicyData(root, cfg, **kw)
    fresh = PolicyData(root, cfg, use_cache=False, **kw)
    assert again.cache_hit and not fresh.cache_hit
    for k in ("logvar", "q", "h", "code"):
        assert torch.equal(again.tactile[k], fresh.tactile[k]) and torch.equal(first.tactile[k], fresh.tactile[k])
    other = PolicyData(root, cfg, **{**kw, "frozen_id": "another checkpoint"})
    assert not other.cache_hit  # keyed by the checkpoint too


def test_runtime_features_equal_training_features(syn, tmp_path):
    """Replaying an episode online gives the cached training features: same background, resize, CMP input."""
    from randomization.dataset.reader import DatasetReader

    root, cmp, _ = syn
    out = tmp_path / "p.pt"
    _train(syn, "restacvla", out, steps=2)
    p = policy.load(out)
    reader = DatasetReader(root)
    ep = sorted(reader.episodes)[1]
    rows = reader.episode_frames(ep)
    cfg = wrist_config("restacvla")
    frozen, info = load_frozen(cfg, cmp, None)
    from policy.pretrain.config import TactileNormConfig

    data = PolicyData(root, cfg, frozen=frozen, frozen_id=info["sha256"],
                      frozen_images=(tuple(info["views"]), info["image_size"]),
                      frozen_norm=PC.from_dict(TactileNormConfig, info["norm"]))
    start = int(np.flatnonzero(data.episode == ep)[0])
    p.reset(0)
    task = data.instructions[int(data.task[start])]
    for i, r in enumerate(rows):
        f = reader.frame(int(r))
        cur = p._see(dict(f, task=task))
        cur["prev_action"] = f["observation.previous_action"]
        got = p._batch(cur)["tactile"]
        for k in ("logvar", "q", "h"):
            assert torch.allclose(got[k][0], data.tactile[k][start + i], atol=1e-4), (i, k)


def test_previous_action_online_is_the_executed_chunk_entry(syn, tmp_path):
    """Action space "delta": the CMP's previous action is the chunk's executed entry."""
    from randomization.dataset.reader import DatasetReader

    out = tmp_path / "p.pt"
    _train(syn, "restacvla", out, steps=2, action_space="delta")
    p = policy.load(out)
    f = DatasetReader(syn[0]).frame(0)
    obs = dict(f, task="synthetic task 0")
    p.reset(0)
    first = p.act(obs).actions
    assert np.array_equal(p._prev_action, np.zeros(7, np.float32))  # episode start, as the factory records
    p.observe(obs)
    assert np.array_equal(p._prev_action, first[0])
    p.observe(obs)
    assert np.array_equal(p._prev_action, first[1])
    p.act(obs)
    assert np.array_equal(p._prev_action, first[2])


def test_previous_action_online_is_the_executed_target_move(syn, tmp_path):
    """Action space "target": the previous action is the env action that moved the observed controller target
    (with the executed entry's gripper bit), and the snapped bits follow the executed entries."""
    from policy.family import action_space as AS
    from randomization.dataset.reader import DatasetReader

    out = tmp_path / "p.pt"
    _train(syn, "restacvla", out, steps=2)
    p = policy.load(out)
    reader = DatasetReader(syn[0])
    frames = [dict(reader.frame(i), task="synthetic task 0") for i in range(4)]
    p.reset(0)
    first = p.act(frames[0])
    assert first.actions is None and first.targets.shape == (p.horizon, 7)
    assert set(np.unique(first.targets[:, 6])) <= {0.0, 1.0}  # env layout: xyz, rotation vector, bit
    assert np.array_equal(p._prev_action, np.zeros(7, np.float32))
    for t in (1, 2):
        p.observe(frames[t])
        want = AS.env_action(frames[t]["observation.controller_target"], frames[t - 1]["observation.controller_target"],
                             first.targets[t - 1, 6], p._space)
        np.testing.assert_allclose(p._prev_action, want, atol=1e-6)
    second = p.act(frames[3])
    assert second.targets.shape == (p.horizon, 7)


def test_bad_input_is_refused_with_the_fix(syn, tmp_path):
    root, cmp, ae = syn
    with pytest.raises(PC.UnknownMethodError, match="use one of vla"):
        train_policy(root, tmp_path / "x.pt", "restac", "smoke", progress=False)
    with pytest.raises(MissingCheckpointError, match="--cmp"):
        train_policy(root, tmp_path / "x.pt", "restacvla", "smoke", model_cfg=wrist_config("restacvla"), progress=False)
    with pytest.raises(MissingCheckpointError, match="--tactile-ae"):
        train_policy(root, tmp_path / "x.pt", "vla-tunit", "smoke", progress=False)
    with pytest.raises(CheckpointError, match="--cmp needs"):
        train_policy(root, tmp_path / "x.pt", "restacvla", "smoke", cmp=ae, progress=False)
    with pytest.raises(StreamMismatchError, match="observation.images.base.*--mode full"):
        train_policy(root, tmp_path / "x.pt", "vla", "smoke", progress=False)  # 3 views; the corpus has the wrist
    other = make_synthetic_corpus(tmp_path / "big-touch", episodes=1, length=12, tactile_hw=(60, 80))
    with pytest.raises(CheckpointError, match="48x64 tactile frames, the dataset has 60x80"):
        train_policy(other, tmp_path / "x.pt", "restacvla", "smoke", cmp=cmp, model_cfg=wrist_config("restacvla"),
                     train_cfg=smoke_train(1), progress=False)
    two_views = make_synthetic_corpus(tmp_path / "two-views", episodes=1, length=12, views=("wrist", "base"))
    from policy.pretrain import config as C
    from policy.pretrain.trainer import train_cmp

    base_cmp = tmp_path / "base-cmp.pt"
    train_cmp(two_views, base_cmp, C.replace(C.cmp_preset("smoke"), views=("base",)),
              C.replace(C.train_preset("smoke"), steps=1), progress=False)
    with pytest.raises(StreamMismatchError, match="observation.images.base"):  # the CMP reads a view the corpus lacks
        train_policy(root, tmp_path / "x.pt", "restacvla", "smoke", cmp=base_cmp, model_cfg=wrist_config("restacvla"),
                     train_cfg=smoke_train(1), progress=False)
    out = tmp_path / "vla.pt"
    _train(syn, "vla", out, steps=1)
    with pytest.raises(CheckpointError, match="holds a vla policy, not dp.*--fresh"):
        _train(syn, "dp", out, steps=1)
    old = make_synthetic_corpus(tmp_path / "before-30", episodes=1, length=12, controller_target=False)
    with pytest.raises(StreamMismatchError, match="observation.controller_target.*regenerate"):
        train_policy(old, tmp_path / "x.pt", "vla", "smoke", model_cfg=wrist_config("vla"), progress=False)
    _train((old, cmp, ae), "vla", tmp_path / "delta.pt", steps=1, action_space="delta")  # the old interface still reads it
    ck = torch.load(out, map_location="cpu", weights_only=False)
    ck["config"]["run"].pop("stats_tasks")
    torch.save(ck, tmp_path / "before-30.pt")
    with pytest.raises(CheckpointError, match="before issue 30.*retrain"):
        policy.load(tmp_path / "before-30.pt")
    with pytest.raises(CheckpointError, match="not a policy"):
        policy.load(cmp)
    with pytest.raises(CheckpointError, match="no checkpoint"):
        policy.load(tmp_path / "missing.pt")


def test_stats_are_per_task_and_exact_on_constant_dimensions(syn, tmp_path):
    """One stats row per task, in the checkpoint and the model; the runtime picks the row by the instruction; a
    dimension constant within a task (the synthetic gripper bit) comes back exactly."""
    out = tmp_path / "p.pt"
    _train(syn, "vla", out, steps=1)
    p = policy.load(out)
    lo, hi = np.asarray(p.run["stats"]["action_lo"]), np.asarray(p.run["stats"]["action_hi"])
    assert p.stats_tasks == ["synthetic task 0", "synthetic task 1"] and lo.shape == (3, 10)  # + every task pooled
    assert not np.allclose(lo[0], lo[1]), "the two tasks' episodes differ: so must their stats"
    np.testing.assert_array_equal(p.model.action_lo.numpy(), lo.astype(np.float32))
    assert (lo[:, -1] == hi[:, -1]).all() and (lo[:, -1] == 0).all()  # the gripper bit: closed throughout
    for row in (0, 1):
        x = torch.tensor(lo[row], dtype=torch.float32)[None, None]
        z = p.model.normalize_actions(x, torch.tensor([row]))
        assert float(z[0, 0, -1]) == -1.0
        back = p.model.unnormalize_actions(z, torch.tensor([row]))
        assert float(back[0, 0, -1]) == 0.0
        torch.testing.assert_close(back[0, 0], x[0, 0], atol=1e-6, rtol=0)
    assert p._stats_row("synthetic task 1") == 1 and p._stats_row("wipe the plate") == 2  # unseen: pooled
    np.testing.assert_allclose(lo[2, :3], np.minimum(lo[0, :3], lo[1, :3]), atol=0.05)


def test_target_tcp_chunks_are_relative_to_the_query_tcp_and_come_back_at_runtime(syn, tmp_path):
    """Action space "target-tcp": entry h of frame t's chunk is the controller target after frame t + h's action
    relative to frame t's TCP; the runtime composes a chunk with the TCP it observes."""
    from policy.family import action_space as AS
    from randomization.dataset.reader import DatasetReader

    root = syn[0]
    data = PolicyData(root, wrist_config("vla", "target-tcp"))
    reader = DatasetReader(root)
    ep = sorted(reader.episodes)[0]
    rows = reader.episode_frames(ep)
    f = [reader.frame(int(r)) for r in rows]
    t, h = 3, 5
    want = AS.relative_pose(f[t]["observation.state"][:6].astype(np.float64),
                            f[t + h + 1]["observation.controller_target"].astype(np.float64))
    start = int(np.flatnonzero(data.episode == ep)[0])
    np.testing.assert_allclose(data.chunk_labels[start + t, h, :6].numpy(), want, atol=1e-6)
    out = tmp_path / "tcp.pt"
    _train(syn, "vla", out, steps=1, action_space="target-tcp")
    p = policy.load(out)
    # A model that predicts frame t's own label chunk: the runtime must give back the recorded controller targets.
    row = torch.tensor([p._stats_row(data.instructions[int(data.task[start])])])
    label = p.model.normalize_actions(data.chunk_labels[start + t][None], row)
    p.model.sample = lambda batch, generator=None: (label, {})
    p.reset(0)
    o = p.act(dict(f[t], task=data.instructions[int(data.task[start])]))
    assert o.targets.shape == (p.horizon, 7)
    after = [f[min(t + k + 1, len(f) - 1)]["observation.controller_target"] for k in range(p.horizon)]
    d = AS.relative_pose(np.asarray(after, np.float64), o.targets[:, :6])
    assert np.abs(d).max() < 1e-5


def test_keep_every_keeps_a_checkpoint_per_interval_and_never_a_users_file(syn, tmp_path):
    from policy.family.trainer import kept_checkpoint

    out = tmp_path / "p.pt"
    root, cmp, ae = syn
    train_policy(root, out, "vla", "smoke", model_cfg=wrist_config("vla"),
                 train_cfg=smoke_train(4, keep_every=2), progress=False)
    kept = [kept_checkpoint(out, s) for s in (2, 4)]
    assert [k.name for k in kept] == ["p.step2.pt", "p.step4.pt"] and all(k.is_file() for k in kept)
    assert policy.load(kept[0]).step == 2 and policy.load(kept[1]).step == 4
    other = tmp_path / "q.pt"
    kept_checkpoint(other, 2).write_text("my notes")
    with pytest.raises(CheckpointError, match="not a tacsim checkpoint"):
        train_policy(root, other, "vla", "smoke", model_cfg=wrist_config("vla"),
                     train_cfg=smoke_train(4, keep_every=2), progress=False)
    assert kept_checkpoint(other, 2).read_text() == "my notes" and not other.exists()


def test_metrics_are_returned_and_written(syn, tmp_path):
    import json

    out = tmp_path / "p.pt"
    m = _train(syn, "dp", out, steps=4)
    for k in ("val_action_mse", "val_action_mse_mean_baseline", "step", "train_seconds_this_run"):
        assert k in m
    assert m["step"] == 4 and m["val_action_mse"] > 0 and m["val_action_mse_mean_baseline"] > 0
    saved = json.loads((tmp_path / "p.pt.metrics.json").read_text())
    assert saved["metrics"]["step"] == 4 and saved["config"]["run"]["method"] == "dp"
    assert saved["config"]["run"]["stats"]["action_lo"] is not None


def test_import_policy_is_cheap_and_names_the_methods():
    import subprocess
    import sys

    code = ("import sys, policy; assert 'torch' not in sys.modules, 'import policy pulled in torch'; "
            "print(','.join(policy.METHODS))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "vla,vla-tresnet,vla-tunit,restacvla,restacvla-novq,restacvla-nogate,dp,dp-restac"
