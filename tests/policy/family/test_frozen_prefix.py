"""A frozen prefix (policy.family.frozen_prefix): methods trained on an encoder's cached per-frame features."""

import numpy as np
import pytest
import torch

import policy
from policy.family import config as PC
from policy.family.data import PolicyData
from policy.family.frozen_prefix import EncoderError, build_cache, prefix_names
from policy.family.trainer import MissingCheckpointError, make_augment, train_policy
from tests.policy.family.corpora import feature_cache, smoke_train, syn, wrist_config  # noqa: F401


@pytest.fixture(scope="module")
def encoder(syn, tmp_path_factory):
    """A smoke `vla` trained end to end on the synthetic corpus: the shared encoder."""
    out = tmp_path_factory.mktemp("encoder") / "enc.pt"
    train_policy(syn[0], out, "vla", "smoke", model_cfg=wrist_config("vla"), train_cfg=smoke_train(4), progress=False)
    return out


def _train(syn, encoder, method, out, steps=4):
    root, cmp, ae = syn
    return train_policy(root, out, method, "smoke", cmp=cmp, tactile_ae=ae, encoder=encoder,
                        model_cfg=wrist_config(method), train_cfg=smoke_train(steps), progress=False)


@pytest.mark.parametrize("method", ["vla", "restacvla", "dp"])
def test_the_prefix_is_the_encoders_and_stays_frozen(syn, encoder, tmp_path, method):
    out = tmp_path / f"{method}.pt"
    m = _train(syn, encoder, method, out)
    assert m["step"] == 4 and np.isfinite(m["val_action_mse"]) and m["prefix_cache_seconds"] > 0
    p, enc = policy.load(out), policy.load(encoder)
    assert p.cfg.prefix == "frozen" and p.stats_tasks == enc.stats_tasks
    mine, theirs = p.model.state_dict(), enc.model.state_dict()
    names = prefix_names(p.model)
    assert names and all(torch.equal(mine[n], theirs[n]) for n in names), "the prefix moved in training"
    trained = [n for n, q in p.model.named_parameters() if q.requires_grad]
    assert trained and not set(trained) & set(names), "a loaded frozen-prefix model trains only its own part"
    from randomization.dataset.reader import DatasetReader

    f = dict(DatasetReader(syn[0]).frame(0), task="synthetic task 0")
    p.reset(0)
    assert p.act(f).targets.shape == (p.horizon, 7)


@pytest.mark.parametrize("method", ["vla", "dp"])
def test_cached_features_give_what_the_images_give(syn, encoder, tmp_path, method):
    """Copy 0 of the cache is the plain prefix: the model's output from it equals its output from the images (to
    float16), so training on the cache trains what the runtime runs; the augmented copies differ."""
    out = tmp_path / f"{method}.pt"
    _train(syn, encoder, method, out, steps=1)
    p = policy.load(out)
    cfg = wrist_config(method)
    cfg = PC.replace(cfg, prefix="frozen")
    data = PolicyData(syn[0], cfg)
    data.use_stats_tasks(p.stats_tasks)
    t = smoke_train(1)
    cache = build_cache(data, p.model, 1, make_augment(t), seed=0)
    idx = torch.arange(0, len(data), 7)
    plain = data.batch(idx, p.model)
    data.frozen_cache = cache
    cached = data.batch(idx, p.model)
    again = data.batch(idx, p.model, copies=torch.ones(len(idx), dtype=torch.long))
    g = torch.Generator().manual_seed(3)
    a = p.model.sample(plain, torch.Generator().manual_seed(3))[0]
    b = p.model.sample(cached, g)[0]
    torch.testing.assert_close(a, b, atol=2e-2, rtol=0)
    key = "prefix_cache" if method == "vla" else "maps"
    if method == "vla":
        enc = p.model.vla.encode_prefix(*p.model.prefix(plain))
        for (k0, v0), (k1, v1), (k2, _) in zip(enc.kv, cached[key].kv, again[key].kv):
            torch.testing.assert_close(k1, k0, atol=1e-2, rtol=1e-2)
            torch.testing.assert_close(v1, v0, atol=1e-2, rtol=1e-2)
            assert (k2 - k1).abs().max() > 1e-2, "the augmented copy should be another input"
    else:
        maps = p.model.obs.feature_maps(plain["images"].flatten(0, 1)).view(*cached[key].shape)
        torch.testing.assert_close(cached[key], maps, atol=1e-2, rtol=1e-2)
        assert (again[key] - cached[key]).abs().max() > 1e-2, "the augmented copy should be another input"


def test_a_frozen_prefix_needs_a_fitting_encoder(syn, encoder, tmp_path):
    root = syn[0]
    with pytest.raises(MissingCheckpointError, match="--encoder"):
        train_policy(root, tmp_path / "x.pt", "vla", "smoke", model_cfg=PC.replace(wrist_config("vla"), prefix="frozen"),
                     train_cfg=smoke_train(1), progress=False)
    with pytest.raises(EncoderError, match="action space is 'target'.*'delta'"):
        train_policy(root, tmp_path / "x.pt", "vla", "smoke", encoder=encoder, model_cfg=wrist_config("vla", "delta"),
                     train_cfg=smoke_train(1), progress=False)
    frozen = tmp_path / "frozen.pt"
    _train(syn, encoder, "vla", frozen, steps=1)
    with pytest.raises(EncoderError, match="trained end to end"):
        _train(syn, frozen, "vla", tmp_path / "y.pt", steps=1)
