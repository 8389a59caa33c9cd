"""Tactile pathways: one token of the trunk's width each, the gate's forms, the frozen part stays frozen."""

import pytest
import torch

from policy.family import config as PC
from policy.family.tactile_tokens import FrozenTactile, ResTacToken, make_pathway
from policy.pretrain import config as C
from policy.pretrain.cmp import CrossModalPredictor

W = 24


def _restac_features(b=5, d=16, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {"logvar": torch.randn(b, generator=g), "q": torch.randn(b, d, generator=g),
            "h": torch.randn(b, d, generator=g), "code": torch.arange(b)}


@pytest.mark.parametrize("kind,features", [
    ("tresnet", {"tactile": torch.rand(3, 3, 32, 40) * 2 - 1}),
    ("tunit", {"z": torch.randn(3, 3, 8, 10)}),
    ("restac", _restac_features(3)),
])
def test_every_pathway_gives_one_token_of_the_width(kind, features):
    torch.manual_seed(0)
    p = make_pathway(PC.tactile_token_preset("smoke", kind), W, latent_shape=(3, 8, 10), primitive_dim=16)
    tok, diag = p(features)
    assert tok.shape == (3, W) and tok.dtype == torch.float32
    assert all(v.shape == (3,) for v in diag.values())


def test_none_pathway_has_no_token():
    tok, diag = make_pathway(PC.tactile_token_preset("smoke", "none"), W)({})
    assert tok is None and diag == {}


def test_gated_token_interpolates_towards_e0_and_e0_starts_at_zero():
    torch.manual_seed(0)
    p = ResTacToken(PC.tactile_token_preset("smoke", "restac"), W, 16)
    assert p.e0.abs().sum() == 0
    torch.nn.init.normal_(p.e0)
    f = _restac_features()
    tok, diag = p(f)
    g = diag["gate"]
    assert ((g > 0) & (g < 1)).all()
    expect = g[:, None] * p.proj(f["q"]) + (1 - g[:, None]) * p.e0
    assert torch.allclose(tok, expect)
    assert torch.equal(diag["code"], f["code"])
    assert torch.allclose(diag["sigma"], torch.exp(0.5 * f["logvar"]))


def test_nogate_gives_g_one_and_the_projected_primitive():
    torch.manual_seed(0)
    p = ResTacToken(PC.tactile_token_preset("smoke", "restac", gate="one"), W, 16)
    torch.nn.init.normal_(p.e0)
    f = _restac_features()
    tok, diag = p(f)
    assert torch.equal(diag["gate"], torch.ones(5))
    assert torch.allclose(tok, p.proj(f["q"]))


def test_novq_reads_h_and_reports_no_code():
    torch.manual_seed(0)
    p = ResTacToken(PC.tactile_token_preset("smoke", "restac", restac_input="h"), W, 16)
    f = _restac_features()
    f2 = dict(f, q=f["q"] + 10)  # q is not read
    assert torch.equal(p(f)[0], p(f2)[0])
    assert not torch.equal(p(f)[0], p(dict(f, h=f["h"] + 1))[0])
    assert "code" not in p(f)[1]


def test_gate_depends_on_sigma():
    torch.manual_seed(0)
    p = ResTacToken(PC.tactile_token_preset("smoke", "restac"), W, 16)
    f = _restac_features()
    g1 = p(f)[1]["gate"]
    g2 = p(dict(f, logvar=f["logvar"] + 3))[1]["gate"]
    assert not torch.allclose(g1, g2)


def test_frozen_cmp_stays_in_eval_mode_without_gradients():
    torch.manual_seed(0)
    cmp = CrossModalPredictor(C.cmp_preset("smoke"))
    fr = FrozenTactile("restac", cmp)
    parent = torch.nn.Sequential(fr)
    parent.train()
    assert not cmp.training and not any(m.training for m in cmp.modules())
    assert not any(p.requires_grad for p in cmp.parameters())
    out = fr(torch.rand(2, 1, 3, 32, 32), torch.zeros(2, 7), torch.rand(2, 3, 32, 40) * 2 - 1)
    assert out["q"].shape == (2, 16) and out["h"].shape == (2, 16) and out["code"].shape == (2,)
    assert out["logvar"].shape == (2,) and not out["q"].requires_grad
