"""Small building blocks shared by the tactile autoencoder, the event encoder and the FiLM decoder."""

from __future__ import annotations

import torch
from torch import nn


def group_norm(c: int, groups: int = 8) -> nn.GroupNorm:
    return nn.GroupNorm(min(groups, c), c)


class ResBlock(nn.Module):
    """Pre-activation residual block: (GroupNorm, act, conv 3x3) twice, plus identity (or 1x1 if widths differ)."""

    def __init__(self, cin: int, cout: int | None = None, act: type[nn.Module] = nn.GELU):
        super().__init__()
        cout = cout or cin
        self.body = nn.Sequential(group_norm(cin), act(), nn.Conv2d(cin, cout, 3, 1, 1),
                                  group_norm(cout), act(), nn.Conv2d(cout, cout, 3, 1, 1))
        self.skip = nn.Identity() if cin == cout else nn.Conv2d(cin, cout, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.skip(x) + self.body(x)


class FiLM(nn.Module):
    """Feature-wise linear modulation: x * (1 + gamma(c)) + beta(c), zero-initialised (starts as identity)."""

    def __init__(self, cond_dim: int, channels: int):
        super().__init__()
        self.proj = nn.Linear(cond_dim, 2 * channels)
        nn.init.zeros_(self.proj.weight)
        nn.init.zeros_(self.proj.bias)

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        gamma, beta = self.proj(cond).chunk(2, dim=-1)
        return x * (1 + gamma[..., None, None]) + beta[..., None, None]
