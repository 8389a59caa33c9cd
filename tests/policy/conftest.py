"""Fixtures of the policy tests: one small synthetic corpus per session, torch on one thread."""

import pytest
import torch

from policy.pretrain import config as C
from policy.pretrain.synthetic import make_synthetic_corpus

torch.set_num_threads(1)


@pytest.fixture(scope="session")
def corpus(tmp_path_factory):
    """2 tasks x 3 episodes x 30 frames, camera 32, tactile 48x64 (aspect of the GelSight Mini)."""
    return make_synthetic_corpus(tmp_path_factory.mktemp("syn") / "corpus", episodes=3, length=30)


@pytest.fixture()
def smoke_cmp_cfg():
    return C.cmp_preset("smoke")


@pytest.fixture()
def smoke_train():
    return C.replace(C.train_preset("smoke"), steps=6, eval_every=3, save_every=3, log_every=2, eval_frames=32)
