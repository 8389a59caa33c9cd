"""Shapes and gradients of every module."""

import pytest
import torch

from policy.common.resnet import ResNet18
from policy.pretrain import config as C
from policy.pretrain.cmp import CrossModalPredictor, VisionPredictor
from policy.pretrain.event_encoder import EventEncoder
from policy.pretrain.primitives import PrimitiveQuantizer
from policy.pretrain.tactile_ae import TactileAutoencoder


def _all_grads(module):
    missing = [n for n, p in module.named_parameters() if p.requires_grad and (p.grad is None or not torch.isfinite(p.grad).all())]
    assert not missing, f"no/invalid gradient for {missing[:5]}"


def test_resnet18_shape_and_grad():
    m = ResNet18(width=8)
    x = torch.rand(2, 3, 32, 32, requires_grad=True)
    y = m(x)
    assert y.shape == (2, 64)
    y.sum().backward()
    _all_grads(m)
    assert x.grad.abs().sum() > 0


def test_resnet18_standard_width_has_resnet18_size():
    # torchvision's resnet18 without the fc layer has 11.18 M parameters (BatchNorm and GroupNorm count the same)
    n = sum(p.numel() for p in ResNet18(64).parameters())
    assert abs(n - 11_176_512) < 1000


def test_tactile_ae_latent_is_3x16x20_at_128x160():
    cfg = C.TactileAEConfig(base_channels=8, codebook_size=64)
    assert cfg.latent_shape == (3, 16, 20)
    m = TactileAutoencoder(cfg)
    x = torch.rand(2, 3, 128, 160) * 2 - 1
    out = m(x)
    assert out["z"].shape == (2, 3, 16, 20)
    assert out["recon"].shape == x.shape
    out["loss"].backward()
    _all_grads(m)


@pytest.mark.parametrize("feature_norm", ["group", "none"])
def test_tactile_ae_without_norm_has_shapes_and_grads(feature_norm):
    m = TactileAutoencoder(C.replace(C.tactile_preset("smoke"), feature_norm=feature_norm))
    x = torch.rand(2, 3, 32, 40) * 2 - 1
    out = m(x)
    assert out["z"].shape == (2, 3, 8, 10) and out["recon"].shape == x.shape
    out["loss"].backward()
    _all_grads(m)


def test_group_norm_encoder_forgets_how_hard_the_gel_is_pressed():
    """Why feature_norm exists: GroupNorm is per-sample scale invariant, so on background-subtracted frames
    (zero in free space) a press 10x fainter moves z from z(0) by as much as the full press."""
    torch.manual_seed(0)
    x = torch.zeros(4, 3, 32, 40)
    x[:, :, 8:20, 10:26] = torch.rand(4, 3, 12, 16) * 0.5
    ratio = {}
    for kind in ("group", "none"):
        enc = TactileAutoencoder(C.replace(C.tactile_preset("smoke"), feature_norm=kind)).eval()
        with torch.no_grad():
            z0 = enc.encode(torch.zeros_like(x[:1])).flatten(1)
            full = (enc.encode(x).flatten(1) - z0).norm(dim=1)
            faint = (enc.encode(0.1 * x).flatten(1) - z0).norm(dim=1)
        ratio[kind] = float((faint / full).mean())
    assert ratio["group"] > 0.8 and 0.05 < ratio["none"] < 0.2, ratio
    with pytest.raises(C.ConfigError, match="feature_norm"):
        C.replace(C.tactile_preset("smoke"), feature_norm="batch")


def test_tactile_ae_rejects_indivisible_size():
    with pytest.raises(C.ConfigError, match="divisible"):
        C.TactileAEConfig(norm=C.TactileNormConfig(height=100, width=160))


def test_event_encoder_shape_and_grad():
    m = EventEncoder(3, 16, 2, 32)
    mu, r = torch.randn(4, 3, 8, 10, requires_grad=True), torch.randn(4, 3, 8, 10, requires_grad=True)
    h = m(mu, r)
    assert h.shape == (4, 32)
    h.sum().backward()
    _all_grads(m)
    assert r.grad.abs().sum() > 0


def test_quantizer_shapes_and_straight_through_gradient():
    q = PrimitiveQuantizer(16, 8, 4, rotation_trick=False)
    h = torch.randn(6, 16, requires_grad=True)
    out, idx, loss = q(h)
    assert out.shape == (6, 16) and idx.shape == (6,) and idx.dtype == torch.long and loss.dim() == 0
    (out.sum() + loss).backward()
    assert h.grad is not None and h.grad.abs().sum() > 0
    assert q.vq.rotation_trick is False


def test_vision_predictor_shapes(smoke_cmp_cfg):
    cfg = C.replace(smoke_cmp_cfg, views=("wrist", "base"))
    m = VisionPredictor(cfg)
    mu, s = m(torch.rand(3, 2, 3, 32, 32), torch.randn(3, 7))
    assert mu.shape == (3, *cfg.tactile.latent_shape) and s.shape == (3,)
    assert ((s > cfg.logvar_min) & (s < cfg.logvar_max)).all()


@pytest.mark.parametrize("freeze", [False, True])
def test_cmp_forward_loss_and_gradients(smoke_cmp_cfg, freeze):
    cfg = smoke_cmp_cfg
    m = CrossModalPredictor(cfg, freeze_ae=freeze).train()
    h, w = cfg.tactile.norm.height, cfg.tactile.norm.width
    tac = torch.rand(4, 3, h, w) * 2 - 1
    out = m(torch.rand(4, 1, 3, 32, 32), torch.randn(4, 7), tac)
    lat = cfg.tactile.latent_shape
    assert out["mu"].shape == out["z"].shape == out["residual"].shape == out["z_hat"].shape == (4, *lat)
    assert out["recon"].shape == tac.shape and out["sigma"].shape == (4,) and out["h"].shape == (4, cfg.primitive_dim)
    terms = m.loss(out, tac)
    assert set(terms) >= {"rec", "nll", "vq", "loss"} and (("ae" in terms) != freeze)
    terms["loss"].backward()
    _all_grads(m)
    if freeze:
        assert all(p.grad is None for p in m.ae.parameters())
