"""The VLA trunk and openpi's flow matching: mask, cache, adaRMS zero init, the sampler on a known distribution."""

import torch

from policy.family import config as PC
from policy.family.flow_matching import euler_sample, flow_matching_loss, interpolate, sample_time
from policy.family.vla import VLATransformer, make_attention_mask


def _vla(extra=1, seed=0):
    torch.manual_seed(seed)
    m = VLATransformer(PC.vla_preset("smoke"), horizon=6, action_dim=7, extra_suffix_tokens=extra)
    # adaRMS modulation starts at zero (identity blocks); randomise it so the suffix really computes.
    for p in m.parameters():
        if p.abs().sum() == 0:
            torch.nn.init.normal_(p, std=0.1)
    return m.eval()


def _inputs(b=2, p=9, w=32, seed=1):
    g = torch.Generator().manual_seed(seed)
    prefix = torch.randn(b, p, w, generator=g)
    valid = torch.ones(b, p, dtype=torch.bool)
    valid[0, -3:] = False  # padded instruction bytes
    noisy, t, extra = torch.randn(b, 6, 7, generator=g), torch.rand(b, generator=g), torch.randn(b, 1, w, generator=g)
    return prefix, valid, noisy, t, extra


def test_mask_is_pi0s_block_mask():
    valid = torch.tensor([[True, True, False, True, True]])
    m = make_attention_mask(valid, torch.tensor([0, 0, 0, 1, 0]))[0]
    assert m[0, :3].tolist() == [True, True, False] and not m[0, 3:].any()  # prefix: no suffix, no padding
    assert m[3].tolist() == [True, True, False, True, True]  # suffix: prefix (not its padding) and itself
    assert m[2, 2]  # a padding query keeps itself (no empty row)


def test_changing_a_noisy_action_token_leaves_the_prefix_unchanged():
    m = _vla()
    prefix, valid, x, t, extra = _inputs()
    v1, p1 = m.forward_joint(prefix, valid, x, t, extra)
    x2 = x.clone()
    x2[:, 3] += 5.0
    v2, p2 = m.forward_joint(prefix, valid, x2, t, extra)
    assert torch.equal(p1, p2)
    assert not torch.allclose(v1, v2)  # the suffix does see it


def test_cached_prefix_gives_the_joint_velocity():
    m = _vla()
    prefix, valid, x, t, extra = _inputs()
    v_joint, _ = m.forward_joint(prefix, valid, x, t, extra)
    v_cached = m.velocity(m.encode_prefix(prefix, valid), x, t, extra)
    assert torch.allclose(v_joint, v_cached, atol=1e-5)
    assert v_cached.shape == (2, 6, 7) and v_cached.dtype == torch.float32


def test_padding_tokens_are_ignored():
    m = _vla()
    prefix, valid, x, t, extra = _inputs()
    p2 = prefix.clone()
    p2[0, -3:] = 100.0  # the padded positions of sample 0
    assert torch.allclose(m.forward_joint(prefix, valid, x, t, extra)[0][0],
                          m.forward_joint(p2, valid, x, t, extra)[0][0], atol=1e-5)


def test_adarms_modulation_starts_at_zero():
    torch.manual_seed(0)
    m = VLATransformer(PC.vla_preset("smoke"), horizon=6, action_dim=7)
    for layer in m.layers:
        for norm in (layer.s_norm1, layer.s_norm2):
            assert norm.mod.weight.abs().sum() == 0 and norm.mod.bias.abs().sum() == 0
    # Identity suffix blocks at init: the velocity depends on the time only through the final norm (zero too),
    # so it does not depend on t at all.
    prefix, valid, x, _, _ = _inputs()
    v1 = m.forward_joint(prefix, valid, x, torch.zeros(2))[0]
    v2 = m.forward_joint(prefix, valid, x, torch.ones(2))[0]
    assert torch.allclose(v1, v2)


def test_flow_matching_recipe():
    torch.manual_seed(0)
    t = sample_time(20000)
    assert t.min() >= 0.001 and t.max() <= 1.0
    assert abs(float(t.mean()) - (0.6 * 0.999 + 0.001)) < 0.01  # Beta(1.5, 1) has mean 0.6
    a, e = torch.zeros(3, 2), torch.ones(3, 2)
    x, u = interpolate(a, e, torch.tensor([1.0, 0.0, 0.25]))
    assert x[:, 0].tolist() == [1.0, 0.0, 0.25] and torch.equal(u, e - a)  # t = 1 is noise


def test_sampler_keeps_two_modes_of_a_chunk_distribution():
    """A chunk of 4 steps is all +1 or all -1 (equally likely): a trained velocity net must give both, not 0."""
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(5, 128), torch.nn.SiLU(), torch.nn.Linear(128, 128), torch.nn.SiLU(),
                              torch.nn.Linear(128, 4))

    def velocity(x, t):
        return net(torch.cat([x.flatten(1), t[:, None]], 1)).view_as(x)

    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    for _ in range(600):
        a = torch.where(torch.rand(256, 1, 1) < 0.5, -1.0, 1.0).expand(256, 4, 1)
        loss = flow_matching_loss(velocity, a)
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        x = euler_sample(velocity, torch.randn(2000, 4, 1, generator=torch.Generator().manual_seed(1)), steps=10)
    mean = x.mean(dim=(1, 2))
    assert 0.35 < float((mean > 0).float().mean()) < 0.65  # both modes, in proportion
    assert float((mean.abs() > 0.7).float().mean()) > 0.9  # near +-1, not collapsed onto the mean 0
    assert float(x.std(dim=1).mean()) < 0.2  # each chunk is coherent: one mode for all its steps
