"""UniT-style tactile autoencoder ("VQ-GAN-lite"): GelSight image 128x160 in [-1, 1] <-> latent z 3x16x20.

The encoder and decoder follow taming's VQGAN layout (conv in, per level residual blocks then a
stride-2 conv, GroupNorm + SiLU, conv out, 1x1 "quant conv"); the quantiser is
vector-quantize-pytorch with UniT's 1024 codes of dimension 3. What is left out ("lite"): the
attention blocks, the patch discriminator and the perceptual loss; the loss is L1 + MSE + the VQ
commitment loss. Downstream modules use the pre-quantisation latent `encode(x)`, as UniT does.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn
from vector_quantize_pytorch import VectorQuantize

from policy.pretrain.blocks import ResBlock, feature_norm
from policy.pretrain.config import TactileAEConfig


class TactileEncoder(nn.Module):
    def __init__(self, cfg: TactileAEConfig):
        super().__init__()
        chans = [cfg.base_channels * m for m in cfg.channel_mult]
        norm = feature_norm(cfg.feature_norm)
        layers: list[nn.Module] = [nn.Conv2d(3, chans[0], 3, 1, 1)]
        cin = chans[0]
        for i, c in enumerate(chans):
            for _ in range(cfg.res_blocks):
                layers.append(ResBlock(cin, c, act=nn.SiLU, norm=norm))
                cin = c
            if i < len(chans) - 1:
                layers.append(nn.Conv2d(cin, cin, 3, 2, 1))
        layers += [ResBlock(cin, cin, act=nn.SiLU, norm=norm), norm(cin), nn.SiLU(),
                   nn.Conv2d(cin, cfg.latent_channels, 3, 1, 1), nn.Conv2d(cfg.latent_channels, cfg.latent_channels, 1)]
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class TactileDecoder(nn.Module):
    def __init__(self, cfg: TactileAEConfig):
        super().__init__()
        chans = [cfg.base_channels * m for m in cfg.channel_mult][::-1]
        norm = feature_norm(cfg.feature_norm)
        layers: list[nn.Module] = [nn.Conv2d(cfg.latent_channels, cfg.latent_channels, 1),
                                   nn.Conv2d(cfg.latent_channels, chans[0], 3, 1, 1),
                                   ResBlock(chans[0], act=nn.SiLU, norm=norm)]
        cin = chans[0]
        for i, c in enumerate(chans):
            for _ in range(cfg.res_blocks):
                layers.append(ResBlock(cin, c, act=nn.SiLU, norm=norm))
                cin = c
            if i < len(chans) - 1:
                layers += [nn.Upsample(scale_factor=2, mode="nearest"), nn.Conv2d(cin, cin, 3, 1, 1)]
        layers += [norm(cin), nn.SiLU(), nn.Conv2d(cin, 3, 3, 1, 1)]
        self.net = nn.Sequential(*layers)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.net(z)


class TactileAutoencoder(nn.Module):
    """x (B, 3, H, W) in [-1, 1] -> z (B, C, H/f, W/f) -> x_hat.

    forward returns a dict: z (pre-quantisation latent), z_q, recon, loss, rec_loss, vq_loss, indices.
    """

    def __init__(self, cfg: TactileAEConfig):
        super().__init__()
        self.cfg = cfg
        self.encoder = TactileEncoder(cfg)
        self.decoder = TactileDecoder(cfg)
        self.vq = None
        if cfg.use_vq:
            self.vq = VectorQuantize(dim=cfg.latent_channels, codebook_size=cfg.codebook_size, decay=0.99,
                                     commitment_weight=cfg.vq_commitment, accept_image_fmap=True,
                                     rotation_trick=False, dead_code_threshold_ratio=0.05)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """The pre-quantisation latent z that the CMP predicts."""
        return self.encoder(x)

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        return self.decoder(z)

    def forward(self, x: torch.Tensor) -> dict:
        return self.loss_from_latent(self.encoder(x), x)

    def loss_from_latent(self, z: torch.Tensor, x: torch.Tensor) -> dict:
        """Quantise and decode an already computed latent z of x (saves a second encoder pass)."""
        if self.vq is not None:
            z_q, idx, vq_loss = self.vq(z)
            vq_loss = vq_loss.sum()
        else:
            z_q, idx, vq_loss = z, None, z.new_zeros(())
        recon = self.decoder(z_q)
        rec = reconstruction_loss(recon, x)
        return {"z": z, "z_q": z_q, "recon": recon, "rec_loss": rec, "vq_loss": vq_loss, "loss": rec + vq_loss,
                "indices": idx}


def reconstruction_loss(recon: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """L1 + MSE, averaged over pixels (the AE's and the CMP's L_rec)."""
    return F.l1_loss(recon, target) + F.mse_loss(recon, target)
