"""What both trainers (`policy.pretrain.trainer`: tactile AE and CMP; `policy.family.trainer`: every
policy) share: the checkpointed Workspace, the seeding, the evaluation subset and the metrics log.

A Workspace owns everything a resumed run needs: the model, the optimizer, the step, the batch
sampler's and torch's RNG states and the resolved config (model, training, run). `save` writes it
atomically (temporary file, fsync, rename), so a killed run leaves either the old or the new checkpoint
(the file's layout: `policy.common.checkpoint`).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from policy.common.checkpoint import FORMAT, checkpoint_versions, load_weights
from tacsim.plain import to_plain


@dataclass
class Workspace:
    """The checkpointed state of one training run.

    `train_cfg` is the trainer's config (policy.pretrain.config.TrainConfig or
    policy.family.config.PolicyTrainConfig): `lr_at` reads its lr, warmup_steps and steps.
    """

    kind: str
    model_cfg: object
    train_cfg: object
    run: dict
    model: torch.nn.Module
    optimizer: torch.optim.Optimizer
    sampler: np.random.Generator
    step: int = 0
    history: list = field(default_factory=list)

    def config(self) -> dict:
        return {"model": to_plain(self.model_cfg), "train": to_plain(self.train_cfg), "run": self.run}

    def state(self) -> dict:
        return {"format": FORMAT, "kind": self.kind, "config": self.config(), "step": self.step,
                "model": self.model.state_dict(), "optimizer": self.optimizer.state_dict(),
                "rng": {"torch": torch.get_rng_state(), "sampler": self.sampler.bit_generator.state},
                "versions": checkpoint_versions()}

    def save(self, path: str | Path) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".tmp-{path.name}")
        with open(tmp, "wb") as f:
            torch.save(self.state(), f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)

    def restore(self, ck: dict, path: str | Path) -> None:
        load_weights(self.model, ck["model"], path)
        self.optimizer.load_state_dict(ck["optimizer"])
        self.step = int(ck["step"])
        torch.set_rng_state(ck["rng"]["torch"])
        self.sampler.bit_generator.state = ck["rng"]["sampler"]

    def lr_at(self, step: int) -> float:
        """Linear warm-up to train_cfg.lr, then cosine decay to a tenth of it at train_cfg.steps."""
        t = self.train_cfg
        if step < t.warmup_steps:
            return t.lr * (step + 1) / t.warmup_steps
        frac = (step - t.warmup_steps) / max(1, t.steps - t.warmup_steps)
        return t.lr * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(1.0, frac))))


def seed_all(seed: int) -> None:
    """Seed torch's and numpy's global generators (dropout masks, augmentation, initial weights)."""
    torch.manual_seed(seed)
    np.random.seed(seed)


def eval_subset(idx: np.ndarray, n: int) -> np.ndarray:
    """At most `n` of the frame indices `idx`, evenly spaced (all of them when there are fewer)."""
    if len(idx) <= n:
        return idx
    return idx[np.linspace(0, len(idx) - 1, n).round().astype(int)]


class MetricsLog:
    """CKPT.metrics.jsonl beside a checkpoint CKPT: one JSON line per log / eval event, appended
    (`fresh`: the old file removed first, for a run that starts at step 0)."""

    def __init__(self, out: Path, fresh: bool):
        self.path = Path(str(out) + ".metrics.jsonl")
        if fresh and self.path.exists():
            self.path.unlink()

    def write(self, rec: dict) -> None:
        with open(self.path, "a") as f:
            f.write(json.dumps(rec) + "\n")
