"""Tactile encoders, the Cross-Modal Predictor, contact primitives and the policies (ResTacVLA and its baselines).

`import policy` stays cheap (no torch): METHODS is a plain tuple, `train_policy` and `load` import
the trainer / runtime on first use.
"""

from policy.family.config import METHODS

__all__ = ["METHODS", "train_policy", "load"]


def train_policy(*args, **kwargs):
    """See policy.family.trainer.train_policy."""
    from policy.family.trainer import train_policy as _train

    return _train(*args, **kwargs)


def load(path):
    """See policy.family.runtime.load: a trained policy implementing policy.interface.Policy."""
    from policy.family.runtime import load as _load

    return _load(path)
