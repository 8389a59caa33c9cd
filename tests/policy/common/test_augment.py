"""policy.common.augment.random_shift: a translated copy of each image, borders replicated, seeded."""

import pytest
import torch

from policy.common.augment import random_shift


def _offset(src, dst, pad):
    """The offsets (dy, dx) in -pad..pad that map the interior of dst exactly onto src."""
    h, w = src.shape[-2:]
    return [(dy, dx) for dy in range(-pad, pad + 1) for dx in range(-pad, pad + 1)
            if torch.equal(dst[:, pad:h - pad, pad:w - pad], src[:, pad + dy:h - pad + dy, pad + dx:w - pad + dx])]


def test_each_image_is_a_translated_copy_within_the_pad():
    g = torch.Generator().manual_seed(0)
    img = torch.rand(3, 2, 3, 20, 24)
    out = random_shift(img, 3, generator=g)
    assert out.shape == img.shape and out.dtype == img.dtype
    for b in range(3):
        for v in range(2):
            hits = _offset(img[b, v], out[b, v], 3)
            assert len(hits) == 1, (b, v, hits)


def test_offsets_differ_between_images_and_repeat_with_the_seed():
    img = torch.rand(16, 1, 3, 12, 12)
    a = random_shift(img, 2, generator=torch.Generator().manual_seed(5))
    b = random_shift(img, 2, generator=torch.Generator().manual_seed(5))
    assert torch.equal(a, b)
    offsets = {tuple(_offset(img[i, 0], a[i, 0], 2)) for i in range(16)}
    assert len(offsets) > 4  # 25 possible offsets, 16 draws


def test_zero_pad_is_the_identity_and_uint8_stays_uint8():
    img = (torch.rand(2, 1, 3, 8, 8) * 255).to(torch.uint8)
    assert random_shift(img, 0) is img
    assert random_shift(img, 1).dtype == torch.uint8


def test_negative_shift_is_refused():
    from policy.pretrain import config as C
    with pytest.raises(C.ConfigError, match="image_shift_px"):
        C.replace(C.train_preset("smoke"), image_shift_px=-1)
