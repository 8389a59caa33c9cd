"""VQ codes get used, dead codes get re-initialised, usage statistics are right."""

import math

import torch

from policy.pretrain.primitives import PrimitiveQuantizer, code_usage


def test_code_usage_and_perplexity():
    u = code_usage([0, 0, 1, 1], 4)
    assert u["used"] == 2 and math.isclose(u["perplexity"], 2.0) and u["counts"] == [2, 2, 0, 0]
    assert code_usage([3] * 10, 4)["perplexity"] == 1.0


def test_codes_are_used_on_diverse_inputs():
    torch.manual_seed(0)
    q = PrimitiveQuantizer(16, 8, 4, decay=0.8, dead_code_ratio=0.1).train()
    centres = torch.randn(8, 16) * 3
    for _ in range(60):
        h = centres[torch.randint(0, 8, (64,))] + 0.1 * torch.randn(64, 16)
        q(h)
    q.eval()
    _, idx, _ = q(centres.repeat_interleave(8, 0) + 0.1 * torch.randn(64, 16))
    assert code_usage(idx, 8)["used"] >= 5


def test_dead_codes_are_reinitialised():
    torch.manual_seed(0)
    q = PrimitiveQuantizer(16, 8, 4, decay=0.8, dead_code_ratio=0.5).train()
    # All mass on code 0: every other code is dead.
    q.vq._codebook.cluster_size.data[:] = 0.0
    q.vq._codebook.cluster_size.data[0, 0] = 100.0
    assert q.dead_codes() == 7
    before = q.codebook.clone()
    q(torch.randn(32, 16))
    after = q.codebook
    changed = (before - after).abs().sum(1) > 1e-6
    assert changed[1:].all(), "dead codes were not replaced from the batch"


def test_eval_mode_does_not_touch_the_codebook():
    q = PrimitiveQuantizer(16, 8, 4).eval()
    before = q.codebook.clone()
    q(torch.randn(32, 16))
    assert torch.equal(before, q.codebook)
