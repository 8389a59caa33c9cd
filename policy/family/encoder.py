"""The shared encoder (issue 30): a `vla` checkpoint trained end to end whose observation side becomes another
method's frozen prefix (policy.family.frozen_prefix). Loading it needs the policy runtime, which is why it
lives here and not beside the prefix's module-level helpers: frozen_prefix stays below model and runtime."""

from __future__ import annotations

from policy.family import config as PC
from policy.family.frozen_prefix import EncoderError

# The prefix-shape fields of the VLA trunk that must match for its weights to be reused.
_VLA_FIELDS = ("width", "depth", "heads", "mlp_ratio", "max_instruction_bytes")


def load_encoder(path, cfg: PC.PolicyConfig):
    """(encoder PolicyModel, info) from a `vla` policy checkpoint trained end to end; raises EncoderError."""
    from assets.files import sha256_file
    from policy.family.runtime import load

    enc = load(path)
    ec = enc.cfg
    problems = []
    if ec.trunk != "vla" or ec.prefix != "trained":
        problems.append(f"it holds a {ec.method} ({ec.trunk}, prefix {ec.prefix}); the encoder is a `vla` trained end "
                        "to end")
    if ec.action_space != cfg.action_space:
        problems.append(f"its action space is {ec.action_space!r}, this method's {cfg.action_space!r}")
    if ec.obs != cfg.obs:
        problems.append(f"its cameras are {ec.obs}, this method reads {cfg.obs} (another --preset?)")
    if cfg.trunk == "vla" and ec.vla is not None:
        diff = [f for f in _VLA_FIELDS if getattr(ec.vla, f) != getattr(cfg.vla, f)]
        if diff:
            problems.append(f"its transformer differs in {', '.join(diff)} (another --preset?)")
    if problems:
        raise EncoderError(f"{path} cannot be the frozen prefix of {cfg.method}: " + "; ".join(problems))
    info = {"path": str(path), "sha256": sha256_file(path), "method": ec.method, "step": enc.step,
            "stats_tasks": list(enc.stats_tasks), "stats": enc.run["stats"],
            "dataset": enc.run["dataset"]["path"]}
    return enc.model, info
