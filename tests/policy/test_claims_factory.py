"""The CMP's claims checked on a corpus from the real factory (issue 6, item 4), not on synthetic data.

A small cmp corpus (2 PegInHole episodes, 178 frames, wrist camera 32 px, tactile 60x80) is generated
with `randomization.factory.generate`, the smoke CMP trains on it for a fixed number of steps with a
fixed seed, and every frame is evaluated. Contact versus free space is the factory's
`contact.environment` (the held peg on the world).

What holds at this size, and is asserted: the corpus labels contact by the world, not by the sensor,
the touch the claims rest on is there (the normalised tactile signal is several times larger in
contact than in free space), and free space collapses onto fewer codes than contact. "Fewer codes" is
measured as perplexity (the effective number of codes, exp of the code entropy) with a margin; the raw
count of codes touched is only asserted not to be larger in free space, since one stray frame adds a
code (contact / free 8 / 4 at seed 0, 3 / 3 at seeds 1 and 2). With feature_norm none (the default)
and 500 steps, perplexity contact / free is 3.78 / 1.63, 2.12 / 1.26 and 2.43 / 1.26 for seeds 0, 1, 2.
Sigma is not higher in contact at this size (0.87-0.91x in those three seeds): it stays a strict
xfail, so the day it starts to hold the suite says so. The larger corpus, where both claims hold on
held-out frames, is in BENCHMARKS.md "Policy".
"""

import numpy as np
import pytest
import torch

from policy import config as C
from policy.data import CMPFrames
from policy.metrics import run_cmp, summarize
from policy.trainer import load_cmp, train_cmp

STEPS = 500
SIGMA_MARGIN = 1.05  # sigma in contact must beat free space by 5 %, not by float noise
PERPLEXITY_MARGIN = 1.3  # contact must use 1.3x the effective codes of free space (1.7-2.3x measured)


@pytest.fixture(scope="module")
def factory_run(tmp_path_factory):
    from randomization.factory import GenerateConfig, generate
    from randomization.specs import RandomizationSpec

    root = tmp_path_factory.mktemp("factory") / "corpus"
    summary = generate(GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=2, out=str(root), seed=0, mode="cmp",
                                      shard_size=2, camera_size=32, tactile_scale=0.25,
                                      spec=RandomizationSpec(dr=("tactile",))), progress=False)
    assert summary["episodes"] == 2, summary
    torch.set_num_threads(1)
    cfg = C.cmp_preset("smoke")
    train = C.replace(C.train_preset("smoke"), steps=STEPS, batch_size=8, warmup_steps=15, seed=0,
                      eval_every=10 ** 9, save_every=STEPS, log_every=50, eval_frames=64)
    ckpt = root.parent / "cmp.pt"
    train_cmp(root, ckpt, cfg, train, fresh=True, progress=False, val_fraction=0.0)
    model = load_cmp(ckpt)
    frames = CMPFrames(root, model.cfg)
    per_frame = run_cmp(model, frames, np.arange(len(frames)))
    return root, frames, summarize(per_frame, model)


def test_factory_corpus_splits_by_the_world_and_shows_touch(factory_run):
    from randomization.dataset.reader import DatasetReader

    root, frames, s = factory_run
    r = DatasetReader(root)
    env = np.concatenate([r.episode(e)["contact.environment"].reshape(-1) for e in sorted(r.episodes)])
    assert frames.contact_source == s["contact_source"] == "contact.environment"
    assert np.array_equal(frames.contact, env) and s["frames_contact"] > 20 and s["frames_free"] > 20
    energy = {}
    for name, lab in (("contact", 1), ("free", 0)):
        energy[name] = float(frames.batch(np.flatnonzero(frames.contact == lab))["tactile"].pow(2).mean())
    assert energy["contact"] > 3 * energy["free"], energy
    assert all(np.isfinite(s[k]) for k in ("rec_mse", "nll", "sigma_contact", "sigma_free"))


@pytest.mark.xfail(strict=True, reason="not reproduced at this size: after 500 smoke steps on 2 episodes sigma is "
                   "lower in contact than in free space (see the module docstring and BENCHMARKS.md Policy)")
def test_sigma_is_higher_in_contact_than_in_free_space(factory_run):
    s = factory_run[2]
    assert s["sigma_contact"] > SIGMA_MARGIN * s["sigma_free"], (s["sigma_contact"], s["sigma_free"])


def test_free_space_collapses_onto_fewer_codes_than_contact(factory_run):
    s = factory_run[2]
    assert s["perplexity_free"] * PERPLEXITY_MARGIN < s["perplexity_contact"], (s["perplexity_free"],
                                                                               s["perplexity_contact"])
    assert s["codes_used_free"] <= s["codes_used_contact"], (s["codes_used_free"], s["codes_used_contact"])
