"""Diffusion Policy's trunk: the schedulers' arguments (every one passed), UNet shapes, seeded DDIM sampling."""

import torch

from policy.family import config as PC
from policy.family.diffusion_policy import ConditionalUnet1D, DiffusionHead, make_schedulers


def test_scheduler_arguments_are_diffusion_policys_not_the_library_defaults():
    ddpm, ddim = make_schedulers(PC.dp_preset("cpu"))
    for s in (ddpm, ddim):
        c = s.config
        assert c.num_train_timesteps == 100 and c.beta_schedule == "squaredcos_cap_v2"
        assert c.prediction_type == "epsilon" and c.clip_sample is True and c.clip_sample_range == 1.0
    assert ddpm.config.variance_type == "fixed_small"
    assert ddim.config.set_alpha_to_one is True
    assert len(ddim.timesteps) == 10 and int(ddim.timesteps[0]) == 90 and int(ddim.timesteps[-1]) == 0


def test_unet_shapes_at_every_preset_depth():
    torch.manual_seed(0)
    for preset in ("smoke", "cpu"):
        cfg = PC.dp_preset(preset)
        net = ConditionalUnet1D(7, 20, cfg)
        x = torch.randn(3, 7, 16)
        y = net(x, torch.tensor([0, 50, 99]), torch.randn(3, 20))
        assert y.shape == x.shape and y.dtype == torch.float32


def test_ddim_sampling_is_seeded_and_clipped():
    torch.manual_seed(0)
    head = DiffusionHead(PC.dp_preset("smoke"), 7, 16, 10).eval()
    cond = torch.randn(2, 10)
    a = head.sample(cond, torch.Generator().manual_seed(3))
    b = head.sample(cond, torch.Generator().manual_seed(3))
    c = head.sample(cond, torch.Generator().manual_seed(4))
    assert a.shape == (2, 16, 7) and torch.equal(a, b) and not torch.equal(a, c)
    assert a.abs().max() <= 1.0 + 1e-6  # clip_sample keeps the chunk in the normalised range


def test_training_loss_is_finite_and_differentiable():
    torch.manual_seed(0)
    head = DiffusionHead(PC.dp_preset("smoke"), 7, 16, 10)
    loss = head.loss(torch.rand(4, 16, 7) * 2 - 1, torch.randn(4, 10))
    loss.backward()
    assert torch.isfinite(loss) and all(p.grad is not None for p in head.unet.parameters())
