"""Corpora and frozen checkpoints shared by the policy tests (session fixtures, imported by the test modules)."""

import os

import pytest
import torch

from policy.family import config as PC
from policy.pretrain import config as C


def wrist_config(method: str, action_space: str = "target") -> PC.PolicyConfig:
    """The smoke config of a method on the wrist view only (the synthetic corpus has no other camera)."""
    cfg = PC.method_config(method, "smoke", action_space)
    return PC.replace(cfg, obs=PC.replace(cfg.obs, views=("wrist",)))


def smoke_train(steps: int = 8, **kw) -> PC.PolicyTrainConfig:
    return PC.replace(PC.train_preset("smoke"), steps=steps, **kw)


def _frozen(root, out_dir):
    train = C.replace(C.train_preset("smoke"), steps=4, eval_every=4, save_every=4)
    from policy.pretrain.trainer import train_cmp, train_tactile_ae

    cmp, ae = out_dir / "cmp.pt", out_dir / "ae.pt"
    train_cmp(root, cmp, C.cmp_preset("smoke"), train, progress=False)
    train_tactile_ae(root, ae, C.tactile_preset("smoke"), train, progress=False)
    return cmp, ae


@pytest.fixture(scope="session")
def feature_cache(tmp_path_factory):
    """Point the frozen-feature cache at a temporary folder for the whole session (the cache root,
    $TACSIM_CACHE_DIR; its assets/ links to the real asset cache, so no asset is rebuilt)."""
    import assets
    from assets.files import ENV_CACHE_DIR

    d = tmp_path_factory.mktemp("feature-cache")
    built = assets.cache_root()
    built.mkdir(parents=True, exist_ok=True)
    (d / "assets").symlink_to(built, target_is_directory=True)
    old = os.environ.get(ENV_CACHE_DIR)
    os.environ[ENV_CACHE_DIR] = str(d)
    yield d
    if old is None:
        os.environ.pop(ENV_CACHE_DIR, None)
    else:
        os.environ[ENV_CACHE_DIR] = old


@pytest.fixture(scope="session")
def syn(corpus, tmp_path_factory, feature_cache):
    """(synthetic corpus, smoke CMP, smoke tactile AE) trained on it."""
    torch.set_num_threads(1)
    cmp, ae = _frozen(corpus, tmp_path_factory.mktemp("syn-frozen"))
    return corpus, cmp, ae


@pytest.fixture(scope="session")
def factory(tmp_path_factory, feature_cache):
    """A full-mode factory corpus (PegInHole + PlugInsertion, 1 episode each, cameras 32 px, touch 60x80) and
    a smoke CMP and tactile AE trained on it."""
    from randomization.factory import GenerateConfig, generate
    from randomization.specs import RandomizationSpec

    root = tmp_path_factory.mktemp("policy-factory") / "corpus"
    s = generate(GenerateConfig(tasks=("tacsim/PegInHole-v0", "tacsim/PlugInsertion-v0"), episodes=1, out=str(root),
                                seed=0, mode="full", shard_size=1, camera_size=32, tactile_scale=0.25,
                                spec=RandomizationSpec(dr=("tactile",))), progress=False)
    # Failed expert episodes are dropped and replaced by the factory's next draw: the tests need one episode of
    # each task (with the foundation gel PlugInsertion's first draw times out, so its second is kept).
    assert s["episodes"] == 2 and s["kept"] == {"tacsim/PegInHole-v0": 1, "tacsim/PlugInsertion-v0": 1}, s
    torch.set_num_threads(1)
    cmp, ae = _frozen(root, root.parent)
    return root, cmp, ae
