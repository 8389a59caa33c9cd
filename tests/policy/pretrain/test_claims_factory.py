"""The CMP's claims checked on a corpus from the real factory (issue 6, item 4), not on synthetic data.

A small cmp corpus (2 PegInHole episodes, 178 frames, wrist camera 32 px, tactile 60x80) is generated
with `randomization.factory.generate`, the smoke CMP trains on it for a fixed number of steps with a
fixed seed, and every frame is evaluated. Contact versus free space is the factory's
`contact.environment` (the held peg on the world).

What holds at this size, and is asserted: the corpus labels contact by the world, not by the sensor,
the touch the claims rest on is there (the normalised tactile signal is at least twice as large in
contact as in free space; 2.3x with the foundation gel since the expert's push home is force-bounded), free space collapses onto fewer codes than contact, and sigma is higher
in contact. "Fewer codes" is measured as perplexity (the effective number of codes, exp of the code
entropy) with a margin; the raw count of codes touched is only asserted not to be larger in free
space, since one stray frame adds a code. With the calibrated optics (the default since issue 17:
the real GelSight Mini's background and slope-to-RGB table) and 500 steps, training seeds 0, 1, 2
give perplexity contact / free 8.68 / 1.58, 4.41 / 1.41, 3.54 / 1.58, codes touched 13 / 5, 7 / 4,
7 / 5, and sigma 1.15x, 1.11x, 1.20x higher in contact. With the analytic optics before it, sigma was
lower in contact at this size (0.87-0.91x; a strict xfail then) and perplexity 3.78 / 1.63,
2.12 / 1.26, 2.43 / 1.26. The larger corpus, where both claims hold on held-out frames, is in
BENCHMARKS.md "Policy".

The gel's PyBullet compliance matters at this size, so the corpus is made with each mode. The figures
above are the constant penalty's (`gel.compliance: penalty`, the default until 2026-12-20). With the
foundation feedback (the default since) the touch is 4.7x larger in contact and free space still uses
fewer codes, but sigma is only 1.008x / 0.999x / 1.003x higher in contact at training seeds 0 / 1 / 2:
that claim is a strict xfail for it here, not a lowered margin. On a 60-episode corpus it holds with
the foundation gel in 3 of 3 seeds (1.59-1.73x, held out; BENCHMARKS.md "The CMP claims on the larger
corpus"). A likely cause, not tested: a gel consistent with the engine keeps the held peg's imprint
near the 20 N grip whether or not the peg touches the world, which two episodes cannot average out.
"""

import numpy as np
import pytest
import torch

from policy.pretrain import config as C
from policy.pretrain.data import CMPFrames
from policy.pretrain.metrics import run_cmp, summarize
from policy.pretrain.trainer import load_cmp, train_cmp

STEPS = 500
SIGMA_MARGIN = 1.05  # sigma in contact must beat free space by 5 %, not by float noise (1.11-1.20x measured)
PERPLEXITY_MARGIN = 1.3  # contact must use 1.3x the effective codes of free space (2.2-5.5x measured)


GELS = ("penalty", "foundation")


@pytest.fixture(scope="module", params=GELS)
def factory_run(request, tmp_path_factory):
    import dataclasses

    from randomization.factory import GenerateConfig, generate
    from randomization.specs import RandomizationSpec
    from tacsim.gelsight.config import load_sensor_config

    folder = tmp_path_factory.mktemp(f"factory-{request.param}")
    shipped = load_sensor_config()
    sensor = folder / "sensor.yaml"
    shipped.replace(gel=dataclasses.replace(shipped.gel, compliance=request.param)).save_yaml(sensor)
    root = folder / "corpus"
    summary = generate(GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=2, out=str(root), seed=0, mode="cmp",
                                      shard_size=2, camera_size=32, tactile_scale=0.25, sensor=str(sensor),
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
    return root, frames, summarize(per_frame, model), request.param


def test_factory_corpus_splits_by_the_world_and_shows_touch(factory_run):
    from randomization.dataset.reader import DatasetReader

    root, frames, s, _ = factory_run
    r = DatasetReader(root)
    env = np.concatenate([r.episode(e)["contact.environment"].reshape(-1) for e in sorted(r.episodes)])
    assert frames.contact_source == s["contact_source"] == "contact.environment"
    assert np.array_equal(frames.contact, env) and s["frames_contact"] > 20 and s["frames_free"] > 20
    energy = {}
    for name, lab in (("contact", 1), ("free", 0)):
        energy[name] = float(frames.batch(np.flatnonzero(frames.contact == lab))["tactile"].pow(2).mean())
    # 3x until the insertion expert's push home became force-bounded (issue 30, 2026-12-24): its contact frames
    # press 5 N in a jam instead of up to 30 N, and the foundation gel's touch energy ratio fell from 4.7x to 2.3x
    # on this corpus (the penalty gel's stays above 3x).
    assert energy["contact"] > 2 * energy["free"], energy
    assert all(np.isfinite(s[k]) for k in ("rec_mse", "nll", "sigma_contact", "sigma_free"))


def test_sigma_is_higher_in_contact_than_in_free_space(factory_run, request):
    s, gel = factory_run[2], factory_run[3]
    if gel == "foundation":
        request.applymarker(pytest.mark.xfail(strict=True, reason="with the foundation gel sigma is 1.00-1.01x "
                                              "higher in contact on 2 episodes (1.59-1.73x on 60; module docstring)"))
    assert s["sigma_contact"] > SIGMA_MARGIN * s["sigma_free"], (s["sigma_contact"], s["sigma_free"])


def test_free_space_collapses_onto_fewer_codes_than_contact(factory_run):
    s = factory_run[2]
    assert s["perplexity_free"] * PERPLEXITY_MARGIN < s["perplexity_contact"], (s["perplexity_free"],
                                                                               s["perplexity_contact"])
    assert s["codes_used_free"] <= s["codes_used_contact"], (s["codes_used_free"], s["codes_used_contact"])
