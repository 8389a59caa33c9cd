"""A frozen prefix: the observation side of a shared encoder, computed once per frame (issue 30).

On two cores a method cannot afford depth while every step runs the cameras' ResNet and the VLA's whole
prefix (0.47 s a step at `cpu`, 22 % of it the ResNet and most of the rest the 60-odd prefix tokens). So
the observation side is trained once per corpus, as its own stage: a `vla` trained end to end (its
objective is the policies' own, flow-matching behaviour cloning of the target chunks of every task), whose
cameras' ResNet, instruction and state embeddings and per-layer prefix weights stand in for the paper's
pre-trained VLM. Every method then freezes them (PolicyConfig.prefix = "frozen") and trains only its own
part on features cached here:

    VLA   each frame's prefix keys and values per layer (the suffix, i.e. the action expert and the
          tactile token, attends to them as at inference: VLATransformer.velocity)
    DP    each frame's ResNet feature maps (the spatial-softmax keypoints and the UNet train on them)

Augmentation cannot be drawn per step on cached features, so each frame is cached plain (copy 0, what
validation reads) and `feature_copies` times augmented (random shift and colour jitter drawn once per copy
from a generator seeded by the trainer's seed: the cache is the same on every run). The cache is held in
memory (float16: ~130 kB a frame for the `cpu` VLA's 4 layers x 64 tokens, ~7 kB for DP's maps) and not
written to disk; it is rebuilt when a run resumes.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from policy.family import config as PC


class EncoderError(ValueError):
    """The encoder checkpoint cannot serve as this method's frozen prefix."""


def prefix_names(model) -> list[str]:
    """State-dict names (parameters and buffers) of the model's prefix: what a frozen prefix takes from the encoder."""
    if model.is_vla:
        keep = ("obs.", "instruction.", "state_proj.", "state_lo", "state_hi")
        layer = (".prefix.", ".p_norm1.", ".p_norm2.")
        return [n for n in model.state_dict() if n.startswith(keep) or (n.startswith("vla.layers.")
                                                                          and any(p in n for p in layer))]
    return [n for n in model.state_dict() if n.startswith("obs.trunk.") or n in ("state_lo", "state_hi")]


def freeze_prefix(model) -> int:
    """Stop the prefix's parameters from training; returns how many there are."""
    names, frozen = set(prefix_names(model)), 0
    for n, p in model.named_parameters():
        if n in names:
            p.requires_grad_(False)
            frozen += p.numel()
    return frozen


def adopt_prefix(model, encoder) -> int:
    """Copy the encoder's prefix into `model` and freeze it; returns the number of frozen parameters."""
    names = prefix_names(model)
    mine, theirs = model.state_dict(), encoder.state_dict()
    with torch.no_grad():
        for n in names:
            if mine[n].shape != theirs[n].shape:
                raise EncoderError(f"the encoder's {n} has shape {tuple(theirs[n].shape)}, the method's "
                                   f"{tuple(mine[n].shape)}")
            mine[n].copy_(theirs[n])
    return freeze_prefix(model)


def _augmented(images: torch.Tensor, augment, seed: int) -> torch.Tensor:
    """`augment(images)` with its randomness from `seed`, leaving torch's global RNG where it was."""
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        return augment(images)


@torch.no_grad()
def build_cache(data, model, copies: int, augment, seed: int, batch: int = 64) -> dict:
    """The frozen prefix of every frame of `data` (policy.family.data.PolicyData), plain and `copies` times augmented.

    Returns:
        VLA: {"kv": (copies + 1, N, layers, 2, heads, P, d) float16, "valid": (N, P) bool}; DP: {"maps":
        (copies + 1, N, V, C, g, g) float16}; plus "seconds".
    """
    t0 = time.perf_counter()
    was = model.training
    model.eval()
    n = len(data)
    # Filled in place: collecting the batches and then concatenating and stacking them held two copies of a VLA's
    # 4.6 GB cache at once and set the training's peak memory (14.0 GiB; 7.0 in place: BENCHMARKS.md).
    feats = None
    valid = []
    for c in range(copies + 1):
        for i in range(0, n, batch):
            idx = torch.arange(i, min(n, i + batch))
            images = data.images[idx].float() / 255.0
            if c > 0:
                images = _augmented(images, augment, int(np.random.SeedSequence([seed, c, i]).generate_state(1)[0]))
            if model.is_vla:
                b = data.prefix_batch(idx, model, images)
                prefix, v = model.prefix(b)
                cache = model.vla.encode_prefix(prefix, v)
                part = torch.stack([torch.stack(kv, 1) for kv in cache.kv], 1).half()  # B L 2 h P d
                if c == 0:
                    valid.append(v)
            else:
                part = model.obs.feature_maps(images).half()
            if feats is None:
                feats = torch.empty((copies + 1, n, *part.shape[1:]), dtype=part.dtype)
            feats[c, i:i + len(idx)] = part
    result = {"kv": feats, "valid": torch.cat(valid)} if model.is_vla else {"maps": feats}
    model.train(was)
    result["seconds"] = time.perf_counter() - t0
    return result


def cache_bytes(cache: dict) -> int:
    return sum(v.numel() * v.element_size() for v in cache.values() if isinstance(v, torch.Tensor))
