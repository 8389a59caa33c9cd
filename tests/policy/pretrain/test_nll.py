"""The prediction NLL: its optimum, and sigma growing where vision predicts touch badly."""

import math

import torch

from policy.pretrain import config as C
from policy.pretrain.cmp import VisionPredictor, gaussian_nll


def test_nll_optimum_is_mse_over_weight():
    torch.manual_seed(0)
    z, mu = torch.randn(1, 3, 4, 5), torch.zeros(1, 3, 4, 5)
    mse = z.pow(2).mean().item()
    for w in (1.0, 0.5):
        s = torch.zeros(1, requires_grad=True)
        opt = torch.optim.Adam([s], lr=0.05)
        for _ in range(600):
            opt.zero_grad()
            gaussian_nll(z, mu, s, w).sum().backward()
            opt.step()
        assert math.isclose(math.exp(s.item()), mse / w, rel_tol=0.02)


def test_sigma_grows_where_the_prediction_is_poor():
    """Dark images: the target latent is a constant (predictable). Bright images: random noise."""
    torch.manual_seed(0)
    cfg = C.cmp_preset("smoke")
    m = VisionPredictor(cfg)
    opt = torch.optim.Adam(m.parameters(), lr=3e-3)
    lat = cfg.tactile.latent_shape
    for _ in range(150):
        bright = torch.rand(16) < 0.5
        img = torch.where(bright[:, None, None, None, None], torch.full((16, 1, 3, 32, 32), 0.9),
                          torch.full((16, 1, 3, 32, 32), 0.1))
        z = torch.where(bright[:, None, None, None], torch.randn(16, *lat), torch.full((16, *lat), 0.3))
        mu, s = m(img, torch.zeros(16, 7))
        opt.zero_grad()
        gaussian_nll(z, mu, s).mean().backward()
        opt.step()
    m.eval()
    with torch.no_grad():
        _, s_dark = m(torch.full((1, 1, 3, 32, 32), 0.1), torch.zeros(1, 7))
        _, s_bright = m(torch.full((1, 1, 3, 32, 32), 0.9), torch.zeros(1, 7))
    sig_dark, sig_bright = math.exp(0.5 * s_dark.item()), math.exp(0.5 * s_bright.item())
    assert sig_bright > 0.7 and sig_dark < 0.3 * sig_bright, (sig_dark, sig_bright)
