"""The VLA trunk: one transformer over [prefix | suffix] with pi0's joint attention and pi0.5's time conditioning.

    prefix  = [image tokens (3 views x g x g) | instruction byte tokens | state token]
    suffix  = [tactile token e_t (if the method has one) | H noisy action tokens]

Every layer has two sets of weights, one for the prefix tokens and one for the suffix (pi0's "action
expert": a mixture of two transformers that attend jointly). The attention mask is pi0's
(`make_attention_mask`): the prefix attends bidirectionally within itself and never to the suffix;
the suffix attends to the prefix and bidirectionally to itself (the tactile token sits in the action
block, so training and inference attend identically). Padding tokens of the instruction are never
attended to.

Flow-matching time t enters only the suffix, through adaptive RMSNorm (pi0.5): each suffix norm is
RMSNorm(x) * (1 + scale) + shift and each residual x + gate * f(.), with (scale, shift, gate) from
a zero-initialised linear layer of the time embedding, so every action-expert block starts as the
identity (adaLN-Zero).

Because the prefix never attends to the suffix, its keys and values do not depend on the noisy
actions: `encode_prefix` computes them once per chunk and `velocity` reuses them at every Euler step
(openpi's KV cache). `forward_joint` runs both in one pass with the explicit 2-D mask (the training
path); tests check that both give the same velocity and that the mask isolates the prefix.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from policy.family.config import VLAConfig


def make_attention_mask(valid: torch.Tensor, block_start: torch.Tensor) -> torch.Tensor:
    """pi0's 2-D attention mask from a padding mask and block starts.

    Args:
        valid: (B, N) bool, False for padding tokens.
        block_start: (N,) or (B, N) int, 1 where a new attention block begins (openpi's `ar_mask`).
            Token i may attend to token j iff cumsum(block_start)[j] <= cumsum(block_start)[i] and
            j is valid: later blocks see earlier ones, never the other way round.
    Returns:
        (B, N, N) bool, True = may attend. Each token may always attend to itself, so a padding
        query's row is never empty (its output is unused: nobody attends to it).
    """
    block = torch.cumsum(block_start.expand(valid.shape).long(), dim=1)
    mask = (block[:, None, :] <= block[:, :, None]) & valid[:, None, :]
    return mask | torch.eye(valid.shape[1], dtype=torch.bool, device=valid.device)[None]


def sinusoidal_embedding(t: torch.Tensor, dim: int, min_period: float, max_period: float) -> torch.Tensor:
    """openpi's posemb_sincos: (B,) -> (B, dim), periods spaced geometrically in [min_period, max_period]."""
    frac = torch.linspace(0.0, 1.0, dim // 2, dtype=torch.float32, device=t.device)
    period = min_period * (max_period / min_period) ** frac
    x = t.float()[:, None] * (2 * math.pi / period[None])
    return torch.cat([torch.sin(x), torch.cos(x)], dim=-1)


class AdaRMSNorm(nn.Module):
    """RMSNorm(x) * (1 + scale) + shift, and a residual gate; (scale, shift, gate) = zero-init Linear(cond)."""

    def __init__(self, width: int):
        super().__init__()
        self.mod = nn.Linear(width, 3 * width)
        nn.init.zeros_(self.mod.weight)
        nn.init.zeros_(self.mod.bias)

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        scale, shift, gate = self.mod(cond)[:, None].chunk(3, dim=-1)
        return F.rms_norm(x, (x.shape[-1],), eps=1e-6) * (1 + scale) + shift, gate


class GeGLU(nn.Module):
    def __init__(self, width: int, hidden: int):
        super().__init__()
        self.up = nn.Linear(width, 2 * hidden)
        self.down = nn.Linear(hidden, width)

    def forward(self, x):
        a, b = self.up(x).chunk(2, dim=-1)
        return self.down(F.gelu(a, approximate="tanh") * b)


class _Expert(nn.Module):
    """One token group's weights in one layer: qkv, output projection, MLP (norms are the caller's)."""

    def __init__(self, width: int, mlp_hidden: int):
        super().__init__()
        self.qkv = nn.Linear(width, 3 * width)
        self.out = nn.Linear(width, width)
        self.mlp = GeGLU(width, mlp_hidden)


class JointLayer(nn.Module):
    def __init__(self, cfg: VLAConfig):
        super().__init__()
        w, self.heads = cfg.width, cfg.heads
        hidden = int(cfg.mlp_ratio * w)
        self.prefix, self.suffix = _Expert(w, hidden), _Expert(w, hidden)
        self.p_norm1, self.p_norm2 = nn.RMSNorm(w, eps=1e-6), nn.RMSNorm(w, eps=1e-6)
        self.s_norm1, self.s_norm2 = AdaRMSNorm(w), AdaRMSNorm(w)

    def _split(self, x):  # (B, N, 3W) -> 3 x (B, heads, N, W/heads)
        b, n, _ = x.shape
        return x.view(b, n, 3, self.heads, -1).permute(2, 0, 3, 1, 4).unbind(0)

    def _merge(self, x):  # (B, heads, N, d) -> (B, N, heads * d)
        return x.transpose(1, 2).flatten(2)

    def prefix_kv(self, xp):
        return self._split(self.prefix.qkv(self.p_norm1(xp)))

    def prefix_rest(self, xp, att):
        xp = xp + self.prefix.out(self._merge(att))
        return xp + self.prefix.mlp(self.p_norm2(xp))

    def suffix_rest(self, xs, att, gate1, cond):
        xs = xs + gate1 * self.suffix.out(self._merge(att))
        h, gate2 = self.s_norm2(xs, cond)
        return xs + gate2 * self.suffix.mlp(h)

    def forward_joint(self, xp, xs, cond, mask):
        qp, kp, vp = self.prefix_kv(xp)
        hs, gate1 = self.s_norm1(xs, cond)
        qs, ks, vs = self._split(self.suffix.qkv(hs))
        att = F.scaled_dot_product_attention(torch.cat([qp, qs], 2), torch.cat([kp, ks], 2), torch.cat([vp, vs], 2),
                                             attn_mask=mask[:, None])
        p = xp.shape[1]
        return self.prefix_rest(xp, att[:, :, :p]), self.suffix_rest(xs, att[:, :, p:], gate1, cond)

    def forward_prefix(self, xp, mask):
        q, k, v = self.prefix_kv(xp)
        att = F.scaled_dot_product_attention(q, k, v, attn_mask=mask[:, None])
        return self.prefix_rest(xp, att), (k, v)

    def forward_suffix(self, xs, cond, kv, prefix_valid):
        hs, gate1 = self.s_norm1(xs, cond)
        qs, ks, vs = self._split(self.suffix.qkv(hs))
        b, s = xs.shape[:2]
        mask = torch.cat([prefix_valid[:, None, :].expand(b, s, -1),
                          torch.ones((b, s, s), dtype=torch.bool, device=xs.device)], dim=2)
        att = F.scaled_dot_product_attention(qs, torch.cat([kv[0], ks], 2), torch.cat([kv[1], vs], 2),
                                             attn_mask=mask[:, None])
        return self.suffix_rest(xs, att, gate1, cond)


class PrefixCache:
    """What the suffix needs from an encoded prefix: per-layer keys and values, and the padding mask."""

    def __init__(self, kv: list, valid: torch.Tensor):
        self.kv, self.valid = kv, valid

    def repeat(self, n: int) -> "PrefixCache":
        """The cache for n samples per prefix (batch b -> b * n, sample-major within a prefix)."""
        return PrefixCache([(k.repeat_interleave(n, 0), v.repeat_interleave(n, 0)) for k, v in self.kv],
                           self.valid.repeat_interleave(n, 0))


class VLATransformer(nn.Module):
    """Prefix tokens + (tactile token, noisy actions, t) -> velocity of the action chunk.

    Args:
        cfg: widths and depth.
        horizon, action_dim: the chunk.
        extra_suffix_tokens: tokens placed before the action tokens in the suffix (1 for a tactile token).
    """

    def __init__(self, cfg: VLAConfig, horizon: int, action_dim: int, extra_suffix_tokens: int = 0):
        super().__init__()
        self.cfg, w = cfg, cfg.width
        self.horizon, self.extra = horizon, extra_suffix_tokens
        self.layers = nn.ModuleList([JointLayer(cfg) for _ in range(cfg.depth)])
        self.action_in = nn.Linear(action_dim, w)
        self.suffix_pos = nn.Parameter(torch.randn(1, extra_suffix_tokens + horizon, w) * 0.02)
        self.time_mlp = nn.Sequential(nn.Linear(w, w), nn.SiLU(), nn.Linear(w, w), nn.SiLU())
        self.final_norm = AdaRMSNorm(w)
        self.action_out = nn.Linear(w, action_dim)

    def _suffix_tokens(self, noisy_actions, extra):
        x = self.action_in(noisy_actions)
        if self.extra:
            x = torch.cat([extra, x], dim=1)
        return x + self.suffix_pos

    def _time(self, t):
        return self.time_mlp(sinusoidal_embedding(t, self.cfg.width, self.cfg.time_min_period,
                                                  self.cfg.time_max_period))

    def _head(self, xs, cond):
        return self.action_out(self.final_norm(xs, cond)[0][:, self.extra:])

    def forward_joint(self, prefix: torch.Tensor, prefix_valid: torch.Tensor, noisy_actions: torch.Tensor,
                      t: torch.Tensor, extra: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """One pass over [prefix | suffix] with the 2-D mask. Returns (velocity (B, H, A), prefix output)."""
        cond = self._time(t)
        xs = self._suffix_tokens(noisy_actions, extra)
        b, p, s = prefix.shape[0], prefix.shape[1], xs.shape[1]
        valid = torch.cat([prefix_valid, torch.ones((b, s), dtype=torch.bool, device=prefix.device)], 1)
        starts = torch.zeros(p + s, dtype=torch.long, device=prefix.device)
        starts[p] = 1  # the suffix is one block after the prefix
        mask = make_attention_mask(valid, starts)
        xp = prefix
        for layer in self.layers:
            xp, xs = layer.forward_joint(xp, xs, cond, mask)
        return self._head(xs, cond), xp

    def encode_prefix(self, prefix: torch.Tensor, prefix_valid: torch.Tensor) -> PrefixCache:
        """Run the prefix alone (it never attends to the suffix) and keep each layer's keys and values."""
        mask = make_attention_mask(prefix_valid, torch.zeros(prefix.shape[1], dtype=torch.long, device=prefix.device))
        kv, xp = [], prefix
        for layer in self.layers:
            xp, cache = layer.forward_prefix(xp, mask)
            kv.append(cache)
        return PrefixCache(kv, prefix_valid)

    def velocity(self, cache: PrefixCache, noisy_actions: torch.Tensor, t: torch.Tensor,
                 extra: torch.Tensor | None = None) -> torch.Tensor:
        """The velocity of the noisy chunk given a cached prefix (one Euler step's model call)."""
        cond = self._time(t)
        xs = self._suffix_tokens(noisy_actions, extra)
        for layer, kv in zip(self.layers, cache.kv):
            xs = layer.forward_suffix(xs, cond, kv, cache.valid)
        return self._head(xs, cond)
