"""Tactile pathways: each turns touch into one token of the trunk's width, plus its diagnostics.

One interface (`TactilePathway.forward(features) -> (token (B, width) or None, diagnostics)`) for
every kind, so a method is a config and a new encoder is one class here:

    none      no token (vla, dp)
    tresnet   normalised tactile image (B, 3, h, w) in [-1, 1] -> ResNet-18 -> Linear        ("w/ T-ResNet")
    tunit     frozen tactile-AE latent z (B, 3, 16, 20) -> conv, conv -> Linear              ("w/ T-UniT")
    restac    frozen CMP -> (log-variance s_t, primitive q_t or event vector h_t)
              p_t = Linear(q_t);  g_t = sigmoid(MLP(s_t)) (or 1);  e_t = g_t p_t + (1 - g_t) e_0   ("ResTacVLA")

`features` are what the frozen part produced (`FrozenTactile`): computed once per dataset and cached
in training (policy.family.data), on the fly at inference (policy.family.runtime); the trainable part is
only this module. The gate reads the CMP's log-variance s_t = 2 log sigma_t, standardised by its
training mean and std (stored as buffers): a monotone function of sigma_t, as the paper's
MLP(sigma_t), on a scale an MLP can use (sigma spans orders of magnitude; the authors' code also
gates on the log-variance). e_0, the "no contact" token, is learnable and zero-initialised.
"""

from __future__ import annotations

import torch
from torch import nn

from policy.common.resnet import ResNet18
from policy.family.config import TactileTokenConfig


class TactilePathway(nn.Module):
    """Base: no token. Subclasses return (token (B, width), diagnostics {name: (B,) tensor})."""

    kind = "none"
    has_token = False
    diagnostics: tuple[str, ...] = ()

    def forward(self, features: dict) -> tuple[torch.Tensor | None, dict]:
        return None, {}


class TResNetToken(TactilePathway):
    kind, has_token = "tresnet", True

    def __init__(self, cfg: TactileTokenConfig, width: int):
        super().__init__()
        self.trunk = ResNet18(cfg.tresnet_width)
        self.proj = nn.Linear(self.trunk.out_dim, width)

    def forward(self, features):
        # ResNet18 expects [0, 1] (it applies ImageNet statistics); the tactile input is in [-1, 1].
        return self.proj(self.trunk((features["tactile"] + 1.0) / 2.0)), {}


class TUniTToken(TactilePathway):
    kind, has_token = "tunit", True

    def __init__(self, cfg: TactileTokenConfig, width: int, latent_shape: tuple[int, int, int]):
        super().__init__()
        c, h, w = latent_shape
        k = cfg.tunit_channels
        self.conv = nn.Sequential(nn.Conv2d(c, k, 3, 2, 1), nn.GroupNorm(min(8, k), k), nn.GELU(),
                                  nn.Conv2d(k, 2 * k, 3, 2, 1), nn.GroupNorm(min(8, 2 * k), 2 * k), nn.GELU())
        with torch.no_grad():
            n = self.conv(torch.zeros(1, c, h, w)).numel()
        self.proj = nn.Linear(n, width)

    def forward(self, features):
        return self.proj(self.conv(features["z"]).flatten(1)), {}


class ResTacToken(TactilePathway):
    """The surprise-aware gated residual tactile token (and its ablations: h for q, g = 1)."""

    kind, has_token = "restac", True

    def __init__(self, cfg: TactileTokenConfig, width: int, primitive_dim: int):
        super().__init__()
        self.input = cfg.restac_input
        self.gated = cfg.gate == "sigma"
        self.proj = nn.Linear(primitive_dim, width)
        self.e0 = nn.Parameter(torch.zeros(width))
        self.gate_mlp = nn.Sequential(nn.Linear(1, cfg.gate_hidden), nn.GELU(), nn.Linear(cfg.gate_hidden, 1))
        self.register_buffer("logvar_mean", torch.zeros(()))
        self.register_buffer("logvar_std", torch.ones(()))
        self.diagnostics = ("gate", "sigma", "code") if self.input == "q" else ("gate", "sigma")

    def set_logvar_stats(self, logvar: torch.Tensor) -> None:
        """Standardise the gate's input with the training frames' log-variance (called once before training)."""
        self.logvar_mean.fill_(float(logvar.mean()))
        self.logvar_std.fill_(float(logvar.std().clamp(min=1e-3)) if len(logvar) > 1 else 1.0)

    def gate(self, logvar: torch.Tensor) -> torch.Tensor:
        if not self.gated:
            return torch.ones_like(logvar)
        s = ((logvar - self.logvar_mean) / self.logvar_std)[:, None]
        return torch.sigmoid(self.gate_mlp(s))[:, 0]

    def forward(self, features):
        p = self.proj(features[self.input])
        g = self.gate(features["logvar"])
        e = g[:, None] * p + (1 - g[:, None]) * self.e0
        diag = {"gate": g, "sigma": torch.exp(0.5 * features["logvar"])}
        if self.input == "q":
            diag["code"] = features["code"]
        return e, diag


def make_pathway(cfg: TactileTokenConfig, width: int, *, latent_shape=None, primitive_dim=None) -> TactilePathway:
    """The pathway of `cfg.kind` (latent_shape for tunit, primitive_dim for restac)."""
    if cfg.kind == "none":
        return TactilePathway()
    if cfg.kind == "tresnet":
        return TResNetToken(cfg, width)
    if cfg.kind == "tunit":
        return TUniTToken(cfg, width, latent_shape)
    return ResTacToken(cfg, width, primitive_dim)


class FrozenTactile(nn.Module):
    """The frozen part of a pathway: the CMP (restac) or the tactile AE's encoder (tunit).

    Always in eval mode, no gradient; its parameters are excluded from the optimizer. Its output is a
    dict of per-frame features (logvar, sigma, q, h, code / z), the same the training cache stores.
    """

    def __init__(self, kind: str, module: nn.Module):
        super().__init__()
        self.kind = kind
        self.net = module
        self.net.requires_grad_(False)
        self.net.eval()

    def train(self, mode: bool = True):
        super().train(mode)
        self.net.eval()  # frozen: dropout and the VQ's EMA updates stay off whatever the parent does
        return self

    @torch.no_grad()
    def forward(self, images: torch.Tensor | None, prev_action: torch.Tensor | None,
                tactile: torch.Tensor) -> dict:
        """images (B, V, 3, S, S) in [0, 1] at the CMP's views and size, prev_action (B, 7), tactile (B, 3, H, W)
        normalised; AE: only `tactile` is read."""
        if self.kind == "tunit":
            return {"z": self.net.encode(tactile)}
        mu, logvar = self.net.predictor(images, prev_action)
        z = self.net.encode_tactile(tactile)
        h = self.net.event(mu, z - mu)
        q, code, _ = self.net.quantizer(h)
        return {"logvar": logvar, "sigma": torch.exp(0.5 * logvar), "q": q, "h": h, "code": code.reshape(-1)}
