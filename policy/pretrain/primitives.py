"""Contact primitives: the event feature h quantised to one code of a small cosine-similarity codebook.

Wraps vector-quantize-pytorch 1.34 (REFERENCE.md):
- cosine similarity, a small codebook dimension (h is projected down before lookup), EMA updates;
- dead-code re-initialisation with `dead_code_threshold_ratio` (a code whose EMA cluster size falls
  below that ratio of the mean cluster size is replaced by a vector of the current batch; the old
  `threshold_ema_dead_code`, an absolute count, is deprecated);
- `rotation_trick=False` by default: the plain straight-through estimator the paper assumes (the
  library's default is ON). The config field turns it back on.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from vector_quantize_pytorch import VectorQuantize


class PrimitiveQuantizer(nn.Module):
    def __init__(self, dim: int, codebook_size: int, codebook_dim: int, decay: float = 0.99,
                 commitment: float = 0.25, dead_code_ratio: float = 0.1, rotation_trick: bool = False):
        super().__init__()
        self.codebook_size = codebook_size
        self.dead_code_ratio = dead_code_ratio
        self.vq = VectorQuantize(dim=dim, codebook_size=codebook_size, codebook_dim=codebook_dim,
                                 use_cosine_sim=True, decay=decay, kmeans_init=False,
                                 commitment_weight=commitment, dead_code_threshold_ratio=dead_code_ratio,
                                 rotation_trick=rotation_trick)

    def forward(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """h (B, dim) -> q (B, dim), code index (B,), VQ loss (scalar)."""
        q, idx, loss = self.vq(h[:, None, :])
        return q[:, 0], idx[:, 0], loss.sum()

    @property
    def cluster_size(self) -> torch.Tensor:
        """EMA count of assignments per code (K,)."""
        return self.vq._codebook.cluster_size[0]

    @property
    def codebook(self) -> torch.Tensor:
        """The codes (K, codebook_dim), unit norm (cosine similarity)."""
        return self.vq._codebook.embed[0]

    def dead_codes(self) -> int:
        """Codes the next training step would re-initialise (EMA cluster size below the threshold)."""
        cs = self.cluster_size
        return int((cs < cs.mean() * self.dead_code_ratio).sum())


def code_usage(indices: torch.Tensor | list, codebook_size: int) -> dict:
    """Usage statistics of a set of code indices: used codes, perplexity exp(H), histogram."""
    idx = torch.as_tensor(indices, dtype=torch.long).reshape(-1)
    counts = torch.bincount(idx, minlength=codebook_size).double()
    if idx.numel() == 0:
        return {"used": 0, "perplexity": 0.0, "counts": counts.long().tolist()}
    p = counts / counts.sum()
    ent = -(p[p > 0] * p[p > 0].log()).sum().item()
    return {"used": int((counts > 0).sum()), "perplexity": math.exp(ent), "counts": counts.long().tolist()}
