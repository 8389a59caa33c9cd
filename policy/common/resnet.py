"""ResNet-18 written out (torchvision does not import beside our torch; no hub weights are used).

Same topology as torchvision's resnet18 (7x7 stem, max pool, 4 stages of 2 BasicBlocks, global
average pool), with GroupNorm instead of BatchNorm: the usual choice when training a visuomotor
encoder from scratch with small batches (Diffusion Policy does the same).
"""

from __future__ import annotations

import torch
from torch import nn


def _norm(c: int) -> nn.GroupNorm:
    return nn.GroupNorm(min(8, c), c)


class BasicBlock(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.n1 = _norm(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.n2 = _norm(cout)
        self.down = None
        if stride != 1 or cin != cout:
            self.down = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), _norm(cout))

    def forward(self, x):
        y = torch.relu(self.n1(self.conv1(x)))
        y = self.n2(self.conv2(y))
        return torch.relu(y + (x if self.down is None else self.down(x)))


class ResNet18(nn.Module):
    """ResNet-18 trunk: (B, 3, H, W) in [0, 1] -> (B, 8 * width) features.

    Args:
        width: channels of the first stage (64 in the standard network); stages are width x 1, 2, 4, 8.
    """

    def __init__(self, width: int = 64, in_channels: int = 3):
        super().__init__()
        self.out_dim = 8 * width
        self.stem = nn.Sequential(nn.Conv2d(in_channels, width, 7, 2, 3, bias=False), _norm(width), nn.ReLU(),
                                  nn.MaxPool2d(3, 2, 1))
        stages, cin = [], width
        for i, mult in enumerate((1, 2, 4, 8)):
            cout = width * mult
            stride = 1 if i == 0 else 2
            stages.append(nn.Sequential(BasicBlock(cin, cout, stride), BasicBlock(cout, cout)))
            cin = cout
        self.stages = nn.Sequential(*stages)
        # ImageNet statistics are a reasonable fixed input normalisation even without ImageNet weights.
        self.register_buffer("mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1), persistent=False)

    def feature_map(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) in [0, 1] -> the last stage's map (B, 8 * width, H/32, W/32): spatial tokens for a VLA."""
        return self.stages(self.stem((x - self.mean) / self.std))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.feature_map(x).mean(dim=(2, 3))
