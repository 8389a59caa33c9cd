"""Flow matching as openpi trains and samples pi0 / pi0.5 (REFERENCE.md "Flow matching as in openpi").

    t ~ Beta(1.5, 1) * 0.999 + 0.001          (t = 1 is noise, t = 0 the data; weighted towards noise)
    x_t = t * eps + (1 - t) * a,  u = eps - a  (the straight path and its constant velocity)
    loss = mean((v_theta(x_t, t) - u)^2)
    sampling: x = eps at t = 1, then `steps` Euler steps x <- x + dt * v_theta(x, t), dt = -1 / steps

Pure functions; the velocity model is passed in, so the sampler is tested alone (tests/policy/family/test_vla.py:
two modes of a 1-D chunk distribution stay two).
"""

from __future__ import annotations

from typing import Callable

import torch


def sample_time(batch: int, device=None) -> torch.Tensor:
    """(batch,) flow-matching times from Beta(1.5, 1) * 0.999 + 0.001 (torch's global RNG: checkpointed)."""
    beta = torch.distributions.Beta(torch.tensor(1.5, device=device), torch.tensor(1.0, device=device))
    return beta.sample((batch,)) * 0.999 + 0.001


def interpolate(actions: torch.Tensor, noise: torch.Tensor, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """x_t = t * noise + (1 - t) * actions and the target velocity u = noise - actions; t is (B,)."""
    tt = t.view(-1, *([1] * (actions.dim() - 1)))
    return tt * noise + (1 - tt) * actions, noise - actions


def flow_matching_loss(velocity: Callable[[torch.Tensor, torch.Tensor], torch.Tensor], actions: torch.Tensor,
                       noise: torch.Tensor | None = None, t: torch.Tensor | None = None) -> torch.Tensor:
    """Mean squared error of velocity(x_t, t) against u = noise - actions (noise, t drawn if not given)."""
    noise = torch.randn_like(actions) if noise is None else noise
    t = sample_time(len(actions), actions.device) if t is None else t
    x_t, u = interpolate(actions, noise, t)
    return (velocity(x_t, t) - u).pow(2).mean()


def euler_sample(velocity: Callable[[torch.Tensor, torch.Tensor], torch.Tensor], noise: torch.Tensor,
                 steps: int = 10) -> torch.Tensor:
    """Integrate dx/dt = velocity(x, t) from t = 1 (x = noise) to t = 0 in `steps` Euler steps."""
    x, dt = noise, -1.0 / steps
    for i in range(steps):
        t = torch.full((len(x),), 1.0 + i * dt, dtype=x.dtype, device=x.device)
        x = x + dt * velocity(x, t)
    return x
