"""Event encoder: [mu, r] (what vision predicted, and the residual touch added) -> contact feature h.

REFERENCE.md (authors' code): concat(mu, z - mu), 6 channels -> conv 3x3 to 64 -> 3 residual blocks
(GroupNorm 8, GELU) -> 1x1 conv -> adaptive max pool -> 64-d. Max pooling keeps a local contact
event from being averaged away by the untouched rest of the gel.
"""

from __future__ import annotations

import torch
from torch import nn

from policy.pretrain.blocks import ResBlock


class EventEncoder(nn.Module):
    def __init__(self, latent_channels: int = 3, channels: int = 64, blocks: int = 3, out_dim: int = 64):
        super().__init__()
        self.out_dim = out_dim
        self.net = nn.Sequential(nn.Conv2d(2 * latent_channels, channels, 3, 1, 1),
                                 *[ResBlock(channels, act=nn.GELU) for _ in range(blocks)],
                                 nn.Conv2d(channels, out_dim, 1), nn.AdaptiveMaxPool2d(1), nn.Flatten())

    def forward(self, mu: torch.Tensor, residual: torch.Tensor) -> torch.Tensor:
        """mu, residual: (B, C, h, w) -> h: (B, out_dim)."""
        return self.net(torch.cat([mu, residual], dim=1))
