"""Image augmentation for CMP training (off unless TrainConfig.image_shift_px > 0).

Random shift (as in DrQ: pad by replicating the border, crop back at a random integer offset): the
vision predictor trained from scratch on a few dozen episodes learns each episode's exact pixels and
predicts touch on unseen episodes worse than the training mean (BENCHMARKS.md "Policy"); small shifts
are the cheapest regulariser that keeps the geometry of what the wrist camera sees.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def random_shift(images: torch.Tensor, pad: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """Shift every image of a (B, V, C, H, W) batch by its own random offset of -pad..pad pixels in x and y.

    Pure: returns a new tensor; pad 0 returns the input. Offsets come from `generator` (default: torch's
    global generator, which the trainer seeds and checkpoints, so training stays reproducible)."""
    if pad <= 0:
        return images
    b, v, c, h, w = images.shape
    x = F.pad(images.reshape(b * v, c, h, w).float(), (pad, pad, pad, pad), mode="replicate")
    off = torch.randint(0, 2 * pad + 1, (b * v, 2), generator=generator)
    out = torch.stack([x[i, :, dy:dy + h, dx:dx + w] for i, (dy, dx) in enumerate(off.tolist())])
    return out.to(images.dtype).reshape(b, v, c, h, w)
