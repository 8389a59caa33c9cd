"""The CMP's claims checked on a corpus from the real factory (issue 6, item 4), not on synthetic data.

A small cmp corpus (2 PegInHole episodes, 178 frames, wrist camera 32 px, tactile 60x80) is generated
with `randomization.factory.generate`, the smoke CMP trains on it for a fixed number of steps with a
fixed seed, and every frame is evaluated. Contact versus free space is the factory's
`contact.environment` (the held peg on the world).

What holds at this size, and is asserted: the corpus labels contact by the world, not by the sensor,
and the touch the claims rest on is there (the normalised tactile signal is several times larger in
contact than in free space). What does not hold at this size (nor reliably at 4 episodes and 800
steps; see BENCHMARKS.md "Policy" for the larger corpus) is the claims themselves: they are asserted
with a margin and marked xfail(strict=True), so the day they start to hold the suite says so.
"""

import numpy as np
import pytest
import torch

from policy import config as C
from policy.data import CMPFrames
from policy.metrics import run_cmp, summarize
from policy.trainer import load_cmp, train_cmp

STEPS = 150
SIGMA_MARGIN = 1.05  # sigma in contact must beat free space by 5 %, not by float noise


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


@pytest.mark.xfail(strict=True, reason="not reproduced at this size: after 150 smoke steps sigma is the same in "
                   "contact and free space (see the module docstring and BENCHMARKS.md Policy)")
def test_sigma_is_higher_in_contact_than_in_free_space(factory_run):
    s = factory_run[2]
    assert s["sigma_contact"] > SIGMA_MARGIN * s["sigma_free"], (s["sigma_contact"], s["sigma_free"])


@pytest.mark.xfail(strict=True, reason="not reproduced at this size: free-space frames use as many codes as "
                   "contact frames (see the module docstring and BENCHMARKS.md Policy)")
def test_free_space_uses_fewer_codes_than_contact(factory_run):
    s = factory_run[2]
    assert s["codes_used_free"] < s["codes_used_contact"], (s["codes_used_free"], s["codes_used_contact"])
    assert s["perplexity_free"] < s["perplexity_contact"], (s["perplexity_free"], s["perplexity_contact"])
