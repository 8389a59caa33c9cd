"""Small building blocks shared by the tactile autoencoder, the event encoder and the FiLM decoder."""

from __future__ import annotations

import torch
from torch import nn


def group_norm(c: int, groups: int = 8) -> nn.GroupNorm:
    return nn.GroupNorm(min(groups, c), c)


def feature_norm(kind: str):
    """A factory c -> normalisation layer: "group" (GroupNorm(8)) or "none" (identity).

    GroupNorm is invariant to the scale of each sample's features, so a network built of it maps a weak
    and a strong input of the same pattern to (nearly) the same output: on background-subtracted
    tactile frames (zero in free space) that discards how hard the gel is pressed.
    """
    if kind == "group":
        return group_norm
    if kind == "none":
        return lambda c: nn.Identity()
    raise ValueError(f"unknown feature norm {kind!r}; use group or none")


class ResBlock(nn.Module):
    """Pre-activation residual block: (GroupNorm, act, conv 3x3) twice, plus identity (or 1x1 if widths differ)."""

    def __init__(self, cin: int, cout: int | None = None, act: type[nn.Module] = nn.GELU, norm=group_norm):
        super().__init__()
        cout = cout or cin
        self.body = nn.Sequential(norm(cin), act(), nn.Conv2d(cin, cout, 3, 1, 1),
                                  norm(cout), act(), nn.Conv2d(cout, cout, 3, 1, 1))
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
