"""Tactile normalisation (the same for sim and real), backgrounds, frames, the contact label."""

import warnings

import numpy as np
import pytest
import torch

from policy.pretrain import config as C
from policy.pretrain.data import (CMPFrames, ContactLabelWarning, StreamMismatchError, check_streams,
                                  environment_contact, normalize_tactile, resize_frames, tactile_background)
from policy.pretrain.synthetic import make_synthetic_corpus


def test_background_subtraction_and_division():
    bg = torch.full((1, 3, 4, 4), 100.0)
    frame = torch.full((1, 3, 4, 4), 100, dtype=torch.uint8)
    for mode in ("subtract", "divide"):
        cfg = C.TactileNormConfig(mode=mode, height=8, width=8)
        assert normalize_tactile(frame, bg, cfg).abs().max() == 0
    frame2 = torch.full((1, 3, 4, 4), 132, dtype=torch.uint8)
    sub = normalize_tactile(frame2, bg, C.TactileNormConfig(mode="subtract", gain=4.0, height=8, width=8))
    assert torch.allclose(sub, torch.full_like(sub, 32 / 255 * 4))
    div = normalize_tactile(frame2, bg, C.TactileNormConfig(mode="divide", gain=1.0, height=8, width=8))
    assert torch.allclose(div, torch.full_like(div, 0.32))
    raw = normalize_tactile(torch.full((1, 3, 2, 2), 255, dtype=torch.uint8), None, C.TactileNormConfig(mode="raw"))
    assert raw.max() == 1.0


def test_background_is_median_of_contact_free_frames():
    frames = torch.zeros((5, 3, 2, 2), dtype=torch.uint8)
    frames[:3] = 50
    frames[3:] = 200
    bg = tactile_background(frames, np.array([0, 0, 0, 1, 1]), C.TactileNormConfig())
    assert (bg == 50).all()
    bg2 = tactile_background(frames, None, C.TactileNormConfig(background_frames=2))
    assert (bg2 == 50).all()


def test_resize_keeps_constant_images_and_shape():
    x = np.full((3, 240, 320, 3), 77, np.uint8)
    y = resize_frames(x, 128, 160)
    assert y.shape == (3, 3, 128, 160) and (y == 77).all()


def test_frames_carry_labels_and_free_space_is_near_zero(corpus):
    from randomization.dataset.reader import DatasetReader

    cfg = C.cmp_preset("smoke")
    with warnings.catch_warnings():
        warnings.simplefilter("error", ContactLabelWarning)  # the column is there: no fallback, no warning
        f = CMPFrames(corpus, cfg)
    assert len(f) == 6 * 30 and f.images.shape[1:] == (1, 3, 32, 32)
    assert set(np.unique(f.contact)) == {0, 1} and f.phase.max() == 4 and set(np.unique(f.task)) == {0, 1}
    r = DatasetReader(corpus)
    env = np.concatenate([r.episode(e)["contact.environment"].reshape(-1) for e in sorted(r.episodes)])
    assert f.contact_source == "contact.environment" and np.array_equal(f.contact, env)
    assert (f.sensor_contact == 1).all()  # as in the factory: the sensor's flag says nothing about the world
    free = np.flatnonzero(f.contact == 0)[:16]
    touch = np.flatnonzero(f.contact == 1)[:16]
    tf, tt = f.batch(free)["tactile"].abs(), f.batch(touch)["tactile"].abs()
    assert tf.mean() < 0.03 and tf.mean() < tt.mean() and tt.amax() > 0.3


def test_aspect_mismatch_is_refused_when_fine_tuning(corpus):
    from randomization.dataset.reader import DatasetReader

    r = DatasetReader(corpus)
    cfg = C.cmp_preset("smoke")
    check_streams(r, cfg, source_hw=(240, 320))  # same 3:4 aspect: fine
    with pytest.raises(StreamMismatchError, match="aspect"):
        check_streams(r, cfg, source_hw=(320, 240))


def test_environment_contact_prefers_the_column_then_the_phase():
    ep = {"phase": np.array([[0], [1], [2], [3], [4]]), "contact": np.ones((5, 1), np.int64)}
    label, src = environment_contact(ep)
    assert src == "phase" and label.tolist() == [0, 0, 1, 1, 1]
    label, src = environment_contact({**ep, "contact.environment": np.array([[0], [1], [0], [1], [0]])})
    assert src == "contact.environment" and label.tolist() == [0, 1, 0, 1, 0]
    assert environment_contact({"contact": np.ones((5, 1))}) == (None, "none")


def test_corpus_without_the_column_falls_back_to_the_phase_and_says_so(tmp_path):
    old = make_synthetic_corpus(tmp_path / "old", episodes=1, length=20, tasks=1, environment_contact=False)
    with pytest.warns(ContactLabelWarning, match="no 'contact.environment' column.*task phase"):
        f = CMPFrames(old, C.cmp_preset("smoke"))
    assert f.contact_source == "phase" and np.array_equal(f.contact, (f.phase >= 2).astype(int))
