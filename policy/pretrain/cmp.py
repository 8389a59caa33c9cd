"""Cross-Modal Predictor (CMP): what should the gel feel, given what the cameras see?

    images (B, V, 3, S, S), previous action (B, 7)
      -> shared ResNet-18 per view, Linear(7, 128) -> fusion MLP (LayerNorm, GELU, dropout)
      -> mu (B, 3, 16, 20) and one scalar log-variance s (B,)
    z = tactile encoder(tactile image)           (pre-quantisation latent of the tactile AE)
    r = z - mu                                   (the residual: what vision did not predict)
    h = EventEncoder(mu, r); q, code = VQ(h)     (the contact primitive)
    z_hat = FiLM(mu; q) -> conv; x_hat = tactile decoder(z_hat)

Loss: L_rec(x_hat, x) + lambda_p * L_pred + L_vq (+ ae_weight * L_ae when the tactile AE trains
jointly). L_pred is the Gaussian NLL of z under N(mu, exp(s) I), per element:
0.5 * (mean((z - mu)^2) * exp(-s) + var_weight * s); its minimum over s is exp(s) = mse / var_weight,
so sigma = exp(s / 2) tracks how badly vision predicts touch. z is detached in L_pred so the encoder
cannot make touch "predictable" by collapsing z.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from policy.common.resnet import ResNet18
from policy.pretrain.blocks import FiLM, ResBlock, group_norm
from policy.pretrain.config import CMPConfig
from policy.pretrain.event_encoder import EventEncoder
from policy.pretrain.primitives import PrimitiveQuantizer
from policy.pretrain.tactile_ae import TactileAutoencoder, reconstruction_loss


class VisionPredictor(nn.Module):
    """Cameras + previous action -> (mu, log-variance)."""

    def __init__(self, cfg: CMPConfig):
        super().__init__()
        self.latent_shape = cfg.tactile.latent_shape
        self.trunk = ResNet18(cfg.resnet_width)
        self.action = nn.Linear(cfg.action_dim, cfg.action_embed)
        layers, width = [], len(cfg.views) * self.trunk.out_dim + cfg.action_embed
        for _ in range(cfg.fusion_depth):
            layers += [nn.Linear(width, cfg.fusion_width), nn.LayerNorm(cfg.fusion_width), nn.GELU(),
                       nn.Dropout(cfg.dropout)]
            width = cfg.fusion_width
        self.fusion = nn.Sequential(*layers)
        self.mu_head = nn.Linear(width, math.prod(self.latent_shape))
        self.logvar_head = nn.Linear(width, 1)
        self.logvar_min, self.logvar_max = cfg.logvar_min, cfg.logvar_max
        # Start at s = 0 (sigma = 1): mid-way between the soft bounds would be an arbitrary prior.
        frac = (0.0 - cfg.logvar_min) / (cfg.logvar_max - cfg.logvar_min)
        nn.init.zeros_(self.logvar_head.weight)
        nn.init.constant_(self.logvar_head.bias, math.log(frac / (1 - frac)))

    def forward(self, images: torch.Tensor, prev_action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        b, v = images.shape[:2]
        feats = self.trunk(images.flatten(0, 1)).view(b, v * self.trunk.out_dim)
        x = self.fusion(torch.cat([feats, self.action(prev_action)], dim=1))
        mu = self.mu_head(x).view(b, *self.latent_shape)
        # Soft bounds keep exp(-s) finite without the zero gradient of a hard clamp.
        s = self.logvar_min + (self.logvar_max - self.logvar_min) * torch.sigmoid(self.logvar_head(x)[:, 0])
        return mu, s


def gaussian_nll(z: torch.Tensor, mu: torch.Tensor, logvar: torch.Tensor, var_weight: float = 1.0) -> torch.Tensor:
    """Per-sample weighted Gaussian NLL with one scalar log-variance per sample (B,), constants dropped."""
    mse = (z - mu).pow(2).flatten(1).mean(1)
    return 0.5 * (mse * torch.exp(-logvar) + var_weight * logvar)


class CrossModalPredictor(nn.Module):
    """The CMP. `ae` may be a pre-trained tactile autoencoder (then frozen: `freeze_ae=True`)."""

    def __init__(self, cfg: CMPConfig, ae: TactileAutoencoder | None = None, freeze_ae: bool = False):
        super().__init__()
        self.cfg = cfg
        self.ae = ae if ae is not None else TactileAutoencoder(cfg.tactile)
        self.freeze_ae = freeze_ae
        if freeze_ae:
            self.ae.requires_grad_(False)
        c = cfg.tactile.latent_channels
        self.predictor = VisionPredictor(cfg)
        self.event = EventEncoder(c, cfg.event_channels, cfg.event_blocks, cfg.primitive_dim)
        self.quantizer = PrimitiveQuantizer(cfg.primitive_dim, cfg.codebook_size, cfg.codebook_dim, cfg.vq_decay,
                                            cfg.vq_commitment, cfg.vq_dead_code_ratio, cfg.rotation_trick)
        self.film_in = nn.Conv2d(c, cfg.film_channels, 3, 1, 1)
        self.film = FiLM(cfg.primitive_dim, cfg.film_channels)
        self.film_out = nn.Sequential(ResBlock(cfg.film_channels), group_norm(cfg.film_channels), nn.GELU(),
                                      nn.Conv2d(cfg.film_channels, c, 3, 1, 1))

    def train(self, mode: bool = True):
        super().train(mode)
        if self.freeze_ae:
            self.ae.eval()
        return self

    def encode_tactile(self, tactile: torch.Tensor) -> torch.Tensor:
        if self.freeze_ae:
            with torch.no_grad():
                return self.ae.encode(tactile)
        return self.ae.encode(tactile)

    def forward(self, images: torch.Tensor, prev_action: torch.Tensor, tactile: torch.Tensor) -> dict:
        """Everything of one step: mu, logvar, sigma, z, residual, h, q, code, z_hat, recon.

        Args:
            images: (B, V, 3, S, S) in [0, 1], views in cfg.views order.
            prev_action: (B, action_dim).
            tactile: (B, 3, H, W) normalised tactile image in [-1, 1] (see policy.pretrain.data).
        """
        mu, logvar = self.predictor(images, prev_action)
        z = self.encode_tactile(tactile)
        return {"mu": mu, "logvar": logvar, "sigma": torch.exp(0.5 * logvar), "z": z, **self.reconstruct(mu, z)}

    def reconstruct(self, mu: torch.Tensor, z: torch.Tensor) -> dict:
        """The path from a prediction mu and a tactile latent z to the reconstruction: residual, primitive,
        FiLM, decoder. Separate from `forward` so that diagnostics can feed another mu (the training mean,
        or z itself for perfect vision) and see what the bottleneck can carry (bench_policy.py bounds)."""
        r = z - mu
        h = self.event(mu, r)
        q, code, vq_loss = self.quantizer(h)
        z_hat = self.film_out(self.film(self.film_in(mu), q))
        return {"residual": r, "h": h, "q": q, "code": code, "vq_loss": vq_loss, "z_hat": z_hat,
                "recon": self.ae.decode(z_hat)}

    def loss(self, out: dict, tactile: torch.Tensor, lambda_pred: float = 1.0, var_weight: float = 1.0,
             ae_weight: float = 1.0) -> dict:
        """L_rec + lambda_p L_pred + L_vq (+ ae_weight L_ae when the AE is not frozen)."""
        rec = reconstruction_loss(out["recon"], tactile)
        nll = gaussian_nll(out["z"].detach(), out["mu"], out["logvar"], var_weight).mean()
        total = rec + lambda_pred * nll + out["vq_loss"]
        terms = {"rec": rec, "nll": nll, "vq": out["vq_loss"]}
        if not self.freeze_ae and ae_weight > 0:
            ae_out = self.ae.loss_from_latent(out["z"], tactile)
            terms["ae"] = ae_out["loss"]
            total = total + ae_weight * ae_out["loss"]
        terms["loss"] = total
        return terms
