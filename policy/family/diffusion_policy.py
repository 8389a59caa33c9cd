"""The Diffusion Policy trunk: a conditional 1-D UNet over the action chunk, DDPM training, DDIM sampling.

REFERENCE.md "Diffusion Policy": residual blocks of two (Conv1d kernel 5, GroupNorm 8, Mish), FiLM
(scale and bias) from the conditioning [diffusion-step embedding, observation features], a UNet
over the horizon (downsample x2 per level, skip connections). The noise schedule is diffusers'
DDPMScheduler with every argument passed (its defaults are 1000 steps and a linear schedule);
inference uses DDIMScheduler with the same schedule and `num_inference_steps` steps.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from policy.family.config import DPConfig


def scheduler_kwargs(cfg: DPConfig) -> dict:
    """DDPMScheduler / DDIMScheduler arguments shared by both (every one stated: library defaults differ)."""
    return dict(num_train_timesteps=cfg.num_train_timesteps, beta_start=cfg.beta_start, beta_end=cfg.beta_end,
                beta_schedule=cfg.beta_schedule, clip_sample=cfg.clip_sample,
                clip_sample_range=cfg.clip_sample_range, prediction_type=cfg.prediction_type)


def make_schedulers(cfg: DPConfig):
    """(DDPMScheduler for training, DDIMScheduler for inference with its timesteps set)."""
    from diffusers import DDIMScheduler, DDPMScheduler

    kw = scheduler_kwargs(cfg)
    ddpm = DDPMScheduler(**kw, variance_type="fixed_small", trained_betas=None, thresholding=False,
                         timestep_spacing="leading", steps_offset=0)
    ddim = DDIMScheduler(**kw, set_alpha_to_one=True, steps_offset=0, thresholding=False, trained_betas=None,
                         timestep_spacing="leading")
    ddim.set_timesteps(cfg.num_inference_steps)
    return ddpm, ddim


def step_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    """Sinusoidal embedding of integer diffusion steps (B,) -> (B, dim)."""
    half = dim // 2
    freq = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device) / max(1, half - 1))
    x = t.float()[:, None] * freq[None]
    return torch.cat([x.sin(), x.cos()], dim=-1)


class Conv1dBlock(nn.Sequential):
    def __init__(self, cin: int, cout: int, kernel: int, groups: int):
        super().__init__(nn.Conv1d(cin, cout, kernel, padding=kernel // 2), nn.GroupNorm(groups, cout), nn.Mish())


class ConditionalResBlock1D(nn.Module):
    """conv block -> FiLM (x * scale + bias from the conditioning) -> conv block, plus a residual 1x1 conv."""

    def __init__(self, cin: int, cout: int, cond_dim: int, kernel: int, groups: int):
        super().__init__()
        self.block1, self.block2 = Conv1dBlock(cin, cout, kernel, groups), Conv1dBlock(cout, cout, kernel, groups)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * cout))
        self.skip = nn.Conv1d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x, cond):
        scale, bias = self.film(cond)[..., None].chunk(2, dim=1)
        return self.block2(self.block1(x) * scale + bias) + self.skip(x)


class ConditionalUnet1D(nn.Module):
    """(B, A, H) noisy actions, (B,) steps, (B, global_cond_dim) -> (B, A, H) predicted noise."""

    def __init__(self, action_dim: int, global_cond_dim: int, cfg: DPConfig):
        super().__init__()
        d, k, g = cfg.step_embed_dim, cfg.kernel_size, cfg.n_groups
        self.step_dim = d
        self.step_mlp = nn.Sequential(nn.Linear(d, 4 * d), nn.Mish(), nn.Linear(4 * d, d))
        cond = d + global_cond_dim
        dims = [action_dim, *cfg.down_dims]
        pairs = list(zip(dims[:-1], dims[1:]))
        self.down = nn.ModuleList()
        for i, (a, b) in enumerate(pairs):
            last = i == len(pairs) - 1
            self.down.append(nn.ModuleList([ConditionalResBlock1D(a, b, cond, k, g),
                                            ConditionalResBlock1D(b, b, cond, k, g),
                                            nn.Conv1d(b, b, 3, 2, 1) if not last else nn.Identity()]))
        mid = cfg.down_dims[-1]
        self.mid = nn.ModuleList([ConditionalResBlock1D(mid, mid, cond, k, g),
                                  ConditionalResBlock1D(mid, mid, cond, k, g)])
        self.up = nn.ModuleList()
        # Every up level upsamples: the deepest level's output is the first skip used (the first level's
        # skip is left unused, as in the reference UNet), so the horizon comes back to H.
        for a, b in reversed(pairs[1:]):
            self.up.append(nn.ModuleList([ConditionalResBlock1D(2 * b, a, cond, k, g),
                                          ConditionalResBlock1D(a, a, cond, k, g),
                                          nn.ConvTranspose1d(a, a, 4, 2, 1)]))
        self.final = nn.Sequential(Conv1dBlock(cfg.down_dims[0], cfg.down_dims[0], k, g),
                                   nn.Conv1d(cfg.down_dims[0], action_dim, 1))

    def forward(self, x: torch.Tensor, steps: torch.Tensor, global_cond: torch.Tensor) -> torch.Tensor:
        cond = torch.cat([self.step_mlp(step_embedding(steps, self.step_dim)), global_cond], dim=-1)
        skips = []
        for r1, r2, down in self.down:
            x = r2(r1(x, cond), cond)
            skips.append(x)
            x = down(x)
        for r in self.mid:
            x = r(x, cond)
        for r1, r2, up in self.up:
            x = r2(r1(torch.cat([x, skips.pop()], dim=1), cond), cond)
            x = up(x)
        return self.final(x)


class DiffusionHead(nn.Module):
    """The UNet with its schedules: `loss(actions, cond)` (DDPM, epsilon) and `sample(cond, generator)` (DDIM)."""

    def __init__(self, cfg: DPConfig, action_dim: int, horizon: int, global_cond_dim: int):
        super().__init__()
        self.cfg, self.action_dim, self.horizon = cfg, action_dim, horizon
        self.unet = ConditionalUnet1D(action_dim, global_cond_dim, cfg)
        self.train_scheduler, self.infer_scheduler = make_schedulers(cfg)

    def loss(self, actions: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """actions (B, H, A) normalised; epsilon-prediction MSE at uniformly drawn steps (torch's global RNG)."""
        x0 = actions.transpose(1, 2)
        noise = torch.randn_like(x0)
        steps = torch.randint(0, self.cfg.num_train_timesteps, (len(x0),), device=x0.device)
        noisy = self.train_scheduler.add_noise(x0, noise, steps)
        return F.mse_loss(self.unet(noisy, steps, cond), noise)

    @torch.no_grad()
    def sample(self, cond: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """DDIM (eta 0) from Gaussian noise drawn from `generator`; returns (B, H, A)."""
        x = torch.randn((len(cond), self.action_dim, self.horizon), generator=generator, dtype=cond.dtype)
        sched = self.infer_scheduler
        for t in sched.timesteps:
            eps = self.unet(x, t.expand(len(x)), cond)
            x = sched.step(eps, t, x, eta=0.0, generator=generator).prev_sample
        return x.transpose(1, 2)
