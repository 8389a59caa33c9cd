"""What `--policy` names, as a `policy.interface.Policy`: the scripted expert, random actions, a checkpoint.

The scripted expert is the one policy that needs more than observations: it reads privileged task
state through the env (``env.unwrapped.expert()`` after reset, ``expert.act(obs, info)`` each step).
It says so with ``needs_env``; the evaluator then calls ``attach(env)`` after each reset and sets
``info`` before each call. Everything else sees only the observations.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import numpy as np

from assets.files import sha256_file
from policy.interface import ObsRequirements, Policy, PolicyOutput

_CALLABLE = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")


class PolicyLoadError(ValueError):
    """--policy does not name a loadable policy."""


class ScriptedExpert:
    """The task's scripted expert (privileged state), queried every control step as `tacsim rollout` does."""

    name = "expert"
    requirements = ObsRequirements(views=(), tactile=False)
    n_action_steps = 1
    horizon = 1  # one action a query
    image_history = 0
    training_draws = frozenset()
    needs_env = True

    def __init__(self):
        self._expert = None
        self.info: dict = {}

    def attach(self, env) -> None:
        """Bind to the env's current episode (after reset): the expert is seeded by the env."""
        self._expert = env.expert()

    def reset(self, seed: int) -> None:
        self._expert = None

    def observe(self, obs: dict) -> None:
        # The experts are state machines advanced by act(); with one action per chunk observe() is
        # never called between acts.
        pass

    def act(self, obs: dict) -> PolicyOutput:
        if self._expert is None:
            raise RuntimeError("ScriptedExpert.act before attach(env): the evaluator binds it after reset")
        a = np.asarray(self._expert.act(obs, self.info), np.float32).reshape(1, 7)
        return PolicyOutput(a, {})


class RandomPolicy:
    """Uniform random actions in [-1, 1]^7, one per control step, seeded per episode."""

    name = "random"
    requirements = ObsRequirements(views=(), tactile=False)
    n_action_steps = 1
    horizon = 1  # one action a query
    image_history = 0
    training_draws = frozenset()

    def __init__(self):
        self._rng = np.random.default_rng(0)

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng(int(seed))

    def observe(self, obs: dict) -> None:
        pass

    def act(self, obs: dict) -> PolicyOutput:
        return PolicyOutput(self._rng.uniform(-1, 1, (1, 7)).astype(np.float32), {})


def load_policy(spec: str) -> Policy:
    """The policy ``spec`` names: "expert", "random", a checkpoint path (``policy.load``), or
    "module:callable" (called with no arguments; for policies defined in code, and for tests).

    Raises:
        FileNotFoundError: a path that does not exist.
        PolicyLoadError: a file ``policy.load`` cannot read, or an object that is not a Policy.
    """
    if spec == "expert":
        return ScriptedExpert()
    if spec == "random":
        return RandomPolicy()
    path = Path(spec)
    if not path.exists() and _CALLABLE.match(spec):
        module, attr = spec.split(":")
        try:
            obj = getattr(importlib.import_module(module), attr)()
        except (ImportError, AttributeError) as exc:
            raise PolicyLoadError(f"--policy {spec}: cannot import it ({exc}); use a POLICY.pt path, expert or random") from None
        return _checked(obj, spec)
    if not path.exists():
        raise FileNotFoundError(f"--policy {spec}: no such checkpoint file; pass a POLICY.pt path, expert or random")
    if not path.is_file():
        raise PolicyLoadError(f"--policy {spec} is a folder; pass the checkpoint file (POLICY.pt)")
    import policy as policy_pkg
    load = getattr(policy_pkg, "load", None)
    if load is None:
        raise PolicyLoadError(f"--policy {spec}: policy.load is not available in this checkout (the policy "
                              "trainer, issue 13); evaluate --policy expert or random for now")
    try:
        obj = load(str(path))
    except Exception as exc:  # torch's unpickling errors are long; name the file and the cause
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise PolicyLoadError(f"--policy {spec}: not a loadable policy checkpoint ({type(exc).__name__}: {first})") from None
    return _checked(obj, spec)


def _checked(obj, spec: str) -> Policy:
    if not isinstance(obj, Policy):
        raise PolicyLoadError(f"--policy {spec} gave a {type(obj).__name__}, which lacks the policy.interface.Policy "
                              "attributes (name, requirements, n_action_steps, training_draws, reset, observe, act)")
    return obj


def policy_identity(spec: str) -> dict:
    """What identifies a policy in an eval folder: its kind and, for a file, the sha256 of its bytes
    (so a checkpoint that was retrained under the same name is a different command, and a moved one
    is the same)."""
    if spec in ("expert", "random"):
        return {"kind": spec}
    path = Path(spec)
    if path.is_file():
        return {"kind": "file", "sha256": sha256_file(path)}
    return {"kind": "callable", "name": spec}
