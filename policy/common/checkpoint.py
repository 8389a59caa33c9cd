"""The checkpoint file every trainer writes (tactile AE, CMP, policy) and every reader checks.

A checkpoint is one torch file holding a dict: ``format`` (`FORMAT`), ``kind`` ("tactile-ae", "cmp",
"policy"), ``config`` (the resolved model / train / run config), ``step``, ``model`` and ``optimizer``
state dicts, ``rng`` and ``versions`` (`checkpoint_versions`); a policy adds its EMA and inference weights.
`policy.common.training.Workspace` writes it; this module reads it back and refuses a file that is not one.
"""

from __future__ import annotations

import platform
from pathlib import Path

import torch

from assets.versions import package_versions

FORMAT = "tacsim-policy-ckpt-1"


class CheckpointError(ValueError):
    """A checkpoint is missing, of the wrong kind, or does not fit the request."""


def checkpoint_versions() -> dict:
    """What a checkpoint records of the software that trained it."""
    return {"python": platform.python_version(),
            **package_versions({"torch": "torch", "vector_quantize_pytorch": "vector-quantize-pytorch"})}


def load_checkpoint(path: str | Path, kind: str | None = None) -> dict:
    """The checkpoint dict at `path` (on the CPU), of `kind` where given.

    Raises:
        CheckpointError: no file, a file torch cannot read, not a tacsim checkpoint, or another kind.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        ck = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # truncated, empty or garbage: torch/pickle raise a dozen different types
        raise CheckpointError(f"{path} cannot be read as a checkpoint ({type(exc).__name__}: "
                              f"{str(exc).strip().splitlines()[0][:120] if str(exc).strip() else 'no detail'}); "
                              "it is damaged or not a tacsim checkpoint: retrain it, or pass another file") from None
    if not isinstance(ck, dict) or ck.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a tacsim policy checkpoint")
    if kind is not None and ck["kind"] != kind:
        raise CheckpointError(f"{path} holds a {ck['kind']} checkpoint, expected {kind}")
    return ck


def own_checkpoint(out: Path) -> dict:
    """The checkpoint at `out` (of any kind), or CheckpointError if tacsim did not write it: a training's
    --out may only resume or (--fresh) replace one of ours. Returned so that a resume reads it once."""
    try:
        return load_checkpoint(out)
    except CheckpointError as exc:
        raise CheckpointError(f"--out {out} exists and is not a tacsim checkpoint ({exc}); tacsim never overwrites "
                              "a file it did not write: choose another --out") from None


def load_weights(model: torch.nn.Module, state: dict, path: str | Path) -> None:
    """load_state_dict with an error that says what probably happened instead of torch's key lists.

    Raises:
        CheckpointError: the weights do not fit the model (`path` names the checkpoint in the message).
    """
    try:
        model.load_state_dict(state)
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0]
        raise CheckpointError(
            f"{path}: its weights do not fit the model its saved config describes ({first[:160]}). It was probably "
            "written by an older tacsim whose config lacked a field that now has another default (tactile "
            "feature_norm was 'group' before 2026-12-15, now 'none'): add the field with its old value to the "
            "checkpoint's config['model'], or retrain") from None
