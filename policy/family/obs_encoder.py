"""The observation encoder every policy shares: one ResNet-18 (GroupNorm, from scratch) over the camera views.

    images (B, V, 3, S, S) in [0, 1]
      -> ResNet-18 feature map per view (B, V, C, g, g), C = 8 * resnet_width, g = S / 32
      -> tokens(): (B, V * g * g, width) spatial tokens + learned view and position embeddings (the VLA's prefix)
      -> keypoints(): (B, V * K * 2) spatial-softmax keypoints per view (Diffusion Policy's input, as its
         reference's robomimic encoder: a 1x1 conv to K maps, a softmax over each map's positions, the
         expected (x, y) of each: features that keep where things are, which a global average pool loses)

The trunk is shared by the views (as pi0's one SigLIP for every camera); the view embedding tells the
transformer which camera a token came from, so no per-view weights are needed.
"""

from __future__ import annotations

import torch
from torch import nn

from policy.common.resnet import ResNet18
from policy.family.config import ObsEncoderConfig


class ObservationEncoder(nn.Module):
    """Cameras -> spatial tokens (VLA) or spatial-softmax keypoints per view (DP).

    Args:
        cfg: views, image size, ResNet width.
        token_width: width of the tokens `tokens()` returns; None = no token projection (DP).
    """

    def __init__(self, cfg: ObsEncoderConfig, token_width: int | None = None, keypoints: int = 0):
        super().__init__()
        self.cfg = cfg
        self.trunk = ResNet18(cfg.resnet_width)
        self.channels = self.trunk.out_dim
        self.n_views = len(cfg.views)
        self.grid = cfg.grid
        self.n_keypoints = keypoints
        self.keypoint_dim = self.n_views * keypoints * 2
        if keypoints:
            self.keypoint_conv = nn.Conv2d(self.channels, keypoints, 1)
            # Positions of the feature map's cells in [-1, 1], row-major (x, y).
            lin = torch.linspace(-1.0, 1.0, self.grid) if self.grid > 1 else torch.zeros(1)
            yy, xx = torch.meshgrid(lin, lin, indexing="ij")
            self.register_buffer("cell_xy", torch.stack([xx.flatten(), yy.flatten()], 1), persistent=False)
        self.proj = None
        if token_width is not None:
            self.proj = nn.Linear(self.channels, token_width)
            self.view_embed = nn.Parameter(torch.zeros(self.n_views, 1, token_width))
            self.pos_embed = nn.Parameter(torch.randn(1, self.grid * self.grid, token_width) * 0.02)
            nn.init.normal_(self.view_embed, std=0.02)

    def feature_maps(self, images: torch.Tensor) -> torch.Tensor:
        """(B, V, 3, S, S) -> (B, V, C, g, g)."""
        b, v = images.shape[:2]
        m = self.trunk.feature_map(images.flatten(0, 1))
        return m.view(b, v, *m.shape[1:])

    def tokens(self, images: torch.Tensor) -> torch.Tensor:
        """(B, V, 3, S, S) -> (B, V * g * g, width): view-major, row-major within a view."""
        m = self.feature_maps(images)  # B V C g g
        b, v, c = m.shape[:3]
        t = self.proj(m.flatten(3).transpose(2, 3))  # B V g*g width
        t = t + self.pos_embed[:, None] + self.view_embed[None]
        return t.reshape(b, -1, t.shape[-1])

    def keypoints(self, images: torch.Tensor) -> torch.Tensor:
        """(B, V, 3, S, S) -> (B, V * K * 2)."""
        return self.keypoints_from_maps(self.feature_maps(images))

    def keypoints_from_maps(self, maps: torch.Tensor) -> torch.Tensor:
        """(B, V, C, g, g) feature maps (cached, with a frozen trunk) -> (B, V * K * 2) expected keypoint positions."""
        b, v = maps.shape[:2]
        logits = self.keypoint_conv(maps.flatten(0, 1).float()).flatten(2)  # B*V K g*g
        xy = torch.softmax(logits, dim=-1) @ self.cell_xy  # B*V K 2
        return xy.reshape(b, v * self.n_keypoints * 2)
