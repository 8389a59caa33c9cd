"""The contract between a policy and whatever runs it in closed loop (`tacsim eval`, the experiments).

A policy is anything with this shape; every learned method (`vla`, `restacvla`, `dp`, ...) loaded by
`policy.load(path)` has it, and the evaluator also wraps the scripted expert and random actions in it.
The evaluator never looks inside: it builds the env from `requirements`, calls `reset` at the start of
each episode, `observe` on every observation it does not ask an action for, and `act` when the
current chunk has been executed (every `n_action_steps` control steps unless told otherwise).

Observations are the env's dict (tasks.env: LeRobot keys, numpy arrays, `task` = the instruction).
A policy that needs history (Diffusion Policy's two observation steps, the CMP's previous action
state_t - state_{t-1}, the episode's no-contact tactile background) keeps it itself from what
`observe` and `act` showed it since the last `reset`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from tacsim.view_cameras import CAMERA_VIEWS, DEFAULT_CAMERA_SIZE

VIEWS = CAMERA_VIEWS


@dataclass(frozen=True)
class ObsRequirements:
    """What a policy consumes, so the evaluator renders nothing else.

    Attributes:
        views: camera views it reads (a subset of base, side, wrist); () = no RGB cameras.
        camera_size: square RGB size in pixels the env must render (the policy may resize further).
        tactile: whether it reads `observation.tactile.image` (the sensor always runs: it is part of
            the physics, the gel's compliance; this only says whether the image is consumed).
        markers: whether it reads `observation.tactile.markers`.
        tactile_scale: the env's tactile image size relative to the native 240 x 320.
    """

    views: tuple[str, ...] = VIEWS
    camera_size: int = DEFAULT_CAMERA_SIZE
    tactile: bool = False
    markers: bool = False
    tactile_scale: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "views", tuple(self.views))
        bad = [v for v in self.views if v not in VIEWS]
        if bad:
            raise ValueError(f"unknown camera view(s) {bad}; use {', '.join(VIEWS)}")


@dataclass
class PolicyOutput:
    """One chunk and its diagnostics: env actions, or controller targets the evaluator turns into them.

    Attributes:
        actions: (H, 7) float32 env actions in [-1, 1] (delta xyz, delta rotation vector, gripper),
            un-normalised: ready for `env.step`. The evaluator executes the first K of them. None when
            `targets` is given.
        info: per-chunk diagnostics, JSON-serialisable scalars: `gate` (g_t), `sigma` (sigma_t),
            `code` (the contact primitive's index) where the method has them; empty otherwise.
        targets: (H, 7) float64 controller targets (xyz m, rotation vector rad, robot base frame: the
            layout of `observation.controller_target`) and the gripper bit (1 open, 0 closed), already
            snapped. At each step the evaluator turns the entry into the env action that moves the
            controller target from the observed `observation.controller_target` to it
            (policy.family.action_space.env_action), so an error in a target is not carried into the next.
    """

    actions: np.ndarray | None = None
    info: dict = field(default_factory=dict)
    targets: np.ndarray | None = None

    def __post_init__(self) -> None:
        if (self.actions is None) == (self.targets is None):
            raise ValueError("PolicyOutput needs either actions or targets (one of them)")


@runtime_checkable
class Policy(Protocol):
    """What `tacsim eval` runs. See the module docstring for the call order."""

    name: str                       # method name (`restacvla`, ...) or `expert` / `random`
    requirements: ObsRequirements
    n_action_steps: int             # actions executed per chunk by default (re-planning period)
    # Optional: how many actions a chunk from `act` holds (the evaluator refuses an --execute beyond it;
    # without the attribute a longer --execute runs what each chunk holds).
    #   horizon: int
    # (global seed, task env id, episode number) of every training episode's draw; the evaluator
    # refuses to evaluate on any of them. Empty for policies not trained on a dataset.
    training_draws: frozenset
    # Optional: how many of the latest observations' camera images `act` reads (its own included; e.g.
    # 1 for the VLA, 2 for Diffusion Policy's two observation steps, 0 for a policy that reads none).
    # The evaluator renders the cameras only for those and shows zeros on the other steps of a chunk;
    # a policy without the attribute gets every observation rendered.
    #   image_history: int

    def reset(self, seed: int) -> None:
        """Start an episode: clear history; seed all sampling noise (same seed -> same actions)."""

    def observe(self, obs: dict) -> None:
        """See an observation without planning (steps inside a chunk)."""

    def act(self, obs: dict) -> PolicyOutput:
        """See `obs` and plan a new chunk from it (and the history since `reset`)."""
