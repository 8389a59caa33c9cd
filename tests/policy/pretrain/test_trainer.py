"""Trainers: metrics file, save/load round trip, resume equals the uninterrupted run, seed reproducibility."""

import json

import pytest
import torch

from policy.common.checkpoint import CheckpointError, load_checkpoint
from policy.pretrain import config as C
from policy.pretrain.data import CMPFrames, StreamMismatchError
from policy.pretrain.trainer import load_cmp, load_tactile_ae, train_cmp, train_tactile_ae


def _weights(path):
    return load_checkpoint(path)["model"]


def _same(a, b):
    return all(torch.equal(a[k], b[k]) for k in a)


def test_train_cmp_writes_metrics_and_round_trips(corpus, smoke_cmp_cfg, smoke_train, tmp_path):
    out = tmp_path / "cmp.pt"
    m = train_cmp(corpus, out, smoke_cmp_cfg, smoke_train, progress=False)
    for key in ("rec_mse", "nll", "codes_used", "perplexity", "dead_codes", "sigma_by_phase", "sigma_contact",
                "sigma_free", "codes_used_contact", "codes_used_free"):
        assert key in m, key
    assert m["contact_source"] == "contact.environment" and m["rec_mse_blank"] > 0
    lines = [json.loads(x) for x in (tmp_path / "cmp.pt.metrics.jsonl").read_text().splitlines()]
    assert {x["event"] for x in lines} == {"train", "eval", "final"}
    assert "samples_per_s" in lines[0]
    ck = load_checkpoint(out, "cmp")
    assert ck["step"] == 6 and ck["config"]["model"] == C.to_dict(smoke_cmp_cfg)
    assert C.from_dict(C.CMPConfig, ck["config"]["model"]) == smoke_cmp_cfg
    model = load_cmp(out)
    frames = CMPFrames(corpus, smoke_cmp_cfg)
    b = frames.batch([0, 20, 40])
    torch.manual_seed(0)
    o1 = model(b["images"], b["prev_action"], b["tactile"])
    o2 = load_cmp(out)(b["images"], b["prev_action"], b["tactile"])
    assert torch.equal(o1["recon"], o2["recon"]) and torch.equal(o1["code"], o2["code"])
    with pytest.raises(CheckpointError, match="cmp checkpoint, expected tactile-ae"):
        load_tactile_ae(out)
    # The held-out episodes are recorded (the primitives figure is measured on them) and never trained on.
    from policy.pretrain.data import split_episodes
    held = ck["config"]["run"]["val_episodes"]
    _, va = split_episodes(frames.episode, 0.2, smoke_train.seed)
    assert held and held == sorted(set(frames.episode[va].tolist()))
    assert ck["config"]["run"]["train_frames"] == int((~torch.isin(torch.as_tensor(frames.episode),
                                                                   torch.as_tensor(held))).sum())


def test_same_seed_same_weights_and_resume_equals_uninterrupted(corpus, smoke_cmp_cfg, smoke_train, tmp_path):
    a, b, c = tmp_path / "a.pt", tmp_path / "b.pt", tmp_path / "c.pt"
    train_cmp(corpus, a, smoke_cmp_cfg, smoke_train, progress=False)
    train_cmp(corpus, b, smoke_cmp_cfg, smoke_train, progress=False)
    assert _same(_weights(a), _weights(b))
    train_cmp(corpus, c, smoke_cmp_cfg, C.replace(smoke_train, steps=3), progress=False)
    assert load_checkpoint(c)["step"] == 3
    train_cmp(corpus, c, smoke_cmp_cfg, smoke_train, progress=False)  # resumes at step 3
    assert load_checkpoint(c)["step"] == 6
    assert _same(_weights(a), _weights(c))
    d = tmp_path / "d.pt"
    train_cmp(corpus, d, smoke_cmp_cfg, C.replace(smoke_train, seed=1), progress=False)
    assert not _same(_weights(a), _weights(d))


def test_resume_refuses_another_model_config(corpus, smoke_cmp_cfg, smoke_train, tmp_path):
    out = tmp_path / "x.pt"
    train_cmp(corpus, out, smoke_cmp_cfg, C.replace(smoke_train, steps=2), progress=False)
    with pytest.raises(CheckpointError, match="different model config; pass --fresh to start over"):
        train_cmp(corpus, out, C.replace(smoke_cmp_cfg, codebook_size=8), smoke_train, progress=False)


def test_tactile_ae_then_frozen_in_cmp_then_fine_tune(corpus, smoke_cmp_cfg, smoke_train, tmp_path):
    ae = tmp_path / "ae.pt"
    m = train_tactile_ae(corpus, ae, smoke_cmp_cfg.tactile, smoke_train, progress=False)
    assert m["rec_mse"] > 0 and m["rec_mse_blank"] > 0 and "codes_used" in m
    ae_model = load_tactile_ae(ae)
    cmp = tmp_path / "cmp.pt"
    train_cmp(corpus, cmp, smoke_cmp_cfg, smoke_train, tactile_ae=ae, progress=False)
    ck = load_checkpoint(cmp)
    assert ck["config"]["run"]["freeze_ae"] is True
    enc = {k[3:]: v for k, v in ck["model"].items() if k.startswith("ae.")}
    assert _same(enc, ae_model.state_dict()), "the frozen AE changed during CMP training"
    ft = tmp_path / "ft.pt"
    train_cmp(corpus, ft, C.cmp_preset("smoke"), C.replace(smoke_train, steps=2), init=cmp, progress=False,
              episodes=[0, 3])
    ck2 = load_checkpoint(ft)
    assert ck2["config"]["run"]["init"] == str(cmp) and ck2["step"] == 2 and ck2["config"]["run"]["episodes"] == [0, 3]


def test_fine_tune_starts_from_the_pretrained_weights(corpus, smoke_cmp_cfg, smoke_train, tmp_path):
    """`train_cmp(init=CKPT)` (sim-to-real fine-tuning) starts from CKPT's weights: after 0 steps the
    fine-tune checkpoint holds exactly the pre-trained parameters, which differ from the fresh init the
    same seed gives; after 2 steps it has moved away from them.

    Injected bug (scripts/mutants.py finetune-skips-pretrained-weights): `load_weights(model,
    init_state, init)` skipped in train_cmp, so "pre-trained" silently becomes "from scratch". The
    earlier check (config, step count, episode list) passed with it; this test fails at its first
    assertion (the step-0 fine-tune weights are the fresh init, not the pre-trained ones)."""
    pre, ft0, fresh, ft = (tmp_path / f"{n}.pt" for n in ("pre", "ft0", "fresh", "ft"))
    train_cmp(corpus, pre, smoke_cmp_cfg, smoke_train, progress=False)
    pretrained = _weights(pre)
    zero = C.replace(smoke_train, steps=0)
    train_cmp(corpus, ft0, C.cmp_preset("smoke"), zero, init=pre, progress=False, episodes=[0, 3])
    train_cmp(corpus, fresh, smoke_cmp_cfg, zero, progress=False)
    assert load_checkpoint(ft0)["step"] == 0
    assert _same(_weights(ft0), pretrained), "fine-tuning did not start from the pre-trained weights"
    assert not _same(_weights(fresh), pretrained)  # so the check above can tell the two apart
    train_cmp(corpus, ft, C.cmp_preset("smoke"), C.replace(smoke_train, steps=2), init=pre, progress=False,
              episodes=[0, 3])
    assert not _same(_weights(ft), pretrained)


def test_missing_stream_is_a_clear_error(corpus, smoke_cmp_cfg, smoke_train, tmp_path):
    cfg = C.replace(smoke_cmp_cfg, views=("wrist", "side"))
    with pytest.raises(StreamMismatchError, match="missing camera stream 'observation.images.side'"):
        train_cmp(corpus, tmp_path / "y.pt", cfg, smoke_train, progress=False)


def test_image_shift_is_reproducible_resumable_and_changes_training(corpus, smoke_cmp_cfg, smoke_train, tmp_path):
    shift = C.replace(smoke_train, image_shift_px=2)
    a, b, c, plain = (tmp_path / f"{n}.pt" for n in ("a", "b", "c", "plain"))
    train_cmp(corpus, a, smoke_cmp_cfg, shift, progress=False)
    train_cmp(corpus, b, smoke_cmp_cfg, shift, progress=False)
    assert _same(_weights(a), _weights(b))
    train_cmp(corpus, c, smoke_cmp_cfg, C.replace(shift, steps=3), progress=False)
    train_cmp(corpus, c, smoke_cmp_cfg, shift, progress=False)  # the shifts' RNG state comes back with the resume
    assert _same(_weights(a), _weights(c))
    train_cmp(corpus, plain, smoke_cmp_cfg, smoke_train, progress=False)
    assert not _same(_weights(a), _weights(plain))


def test_a_checkpoint_from_before_a_default_changed_gets_a_clear_error(corpus, smoke_cmp_cfg, smoke_train, tmp_path):
    """A config written before `feature_norm` existed loads with today's default ("none"), which has no
    GroupNorm weights: the loaders name the likely cause instead of raising torch's key lists."""
    group = C.replace(smoke_cmp_cfg, tactile=C.replace(smoke_cmp_cfg.tactile, feature_norm="group"))
    out = tmp_path / "old.pt"
    train_cmp(corpus, out, group, C.replace(smoke_train, steps=2), progress=False)
    ck = torch.load(out, weights_only=False)
    del ck["config"]["model"]["tactile"]["feature_norm"]
    torch.save(ck, out)
    with pytest.raises(CheckpointError, match="older tacsim.*feature_norm"):
        load_cmp(out)
    with pytest.raises(CheckpointError, match="older tacsim"):
        train_cmp(corpus, out, smoke_cmp_cfg, smoke_train, progress=False)  # resume
    with pytest.raises(CheckpointError, match="older tacsim"):
        train_cmp(corpus, tmp_path / "ft.pt", smoke_cmp_cfg, smoke_train, init=out, progress=False)
