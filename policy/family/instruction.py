"""Instruction tokens: the UTF-8 bytes of the instruction, each embedded by a learned table (ByT5-style).

Why bytes and not a pre-trained text encoder: no PyPI package here ships a text encoder's weights
(transformers / sentence-transformers fetch them from the Hub at run time, which this project forbids),
and a real tokenizer's ids (e.g. a SentencePiece model) need a vocabulary file we would have to vendor.
Bytes need neither: the vocabulary is the 256 byte values, nothing is downloaded, any instruction
(including one the policy never saw) maps to tokens, and the prefix transformer learns the embedding.
For the 5 fixed task strings of tacsim the trade-off (longer sequences: ~30 tokens for ~30 characters,
where a BPE tokenizer would give ~8) costs a few ms per chunk at the `cpu` preset and nothing in
generality that a frozen encoder would give for 5 strings. Ids: 0 = padding, byte b -> b + 1.
"""

from __future__ import annotations

import torch
from torch import nn

PAD = 0
VOCAB = 257


def encode_instructions(texts: list[str], max_bytes: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Byte ids (B, L) int64 and a validity mask (B, L) bool; L = min(max_bytes, longest text in bytes)."""
    raw = [t.encode("utf-8")[:max_bytes] for t in texts]
    length = max(1, max(len(r) for r in raw))
    ids = torch.zeros((len(raw), length), dtype=torch.long)
    for i, r in enumerate(raw):
        if r:
            ids[i, :len(r)] = torch.tensor(list(r), dtype=torch.long) + 1
    return ids, ids != PAD


class InstructionEmbedding(nn.Module):
    """Byte ids (B, L) -> tokens (B, L, width): learned byte embedding + learned position embedding."""

    def __init__(self, width: int, max_bytes: int):
        super().__init__()
        self.max_bytes = max_bytes
        self.byte = nn.Embedding(VOCAB, width, padding_idx=PAD)
        self.pos = nn.Parameter(torch.randn(1, max_bytes, width) * 0.02)
        nn.init.normal_(self.byte.weight, std=0.02)

    def forward(self, ids: torch.Tensor) -> torch.Tensor:
        return self.byte(ids) + self.pos[:, : ids.shape[1]]
