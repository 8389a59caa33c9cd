"""Test doubles of policy.interface.Policy: fixed chunks, and a record of how the evaluator called them."""

from __future__ import annotations

import numpy as np

from policy.interface import ObsRequirements, PolicyOutput

HOLD = np.array([0, 0, 0, 0, 0, 0, -1], np.float32)  # keep still, gripper closed on the part


class FixedChunkPolicy:
    """Returns a chunk of ``horizon`` copies of HOLD (plus a step-dependent x nudge so executed
    actions are traceable) and gate/sigma/code diagnostics; records every call.

    ``calls``: ("reset", seed) / ("observe", n) / ("act", n) with n the index of the observation
    since reset; ``seen``: the observations it was shown (copies), when ``keep_obs``.
    """

    def __init__(self, horizon=4, n_action_steps=3, views=(), camera_size=32, training_draws=(), keep_obs=False):
        self.name = "fixed-chunk"
        self.requirements = ObsRequirements(views=tuple(views), camera_size=camera_size, tactile=True, markers=True)
        self.n_action_steps = n_action_steps
        self.training_draws = frozenset(training_draws)
        self.horizon = horizon
        self.keep_obs = keep_obs
        self.calls: list[tuple] = []
        self.seen: list[dict] = []
        self._n = 0
        self._rng = None

    def reset(self, seed):
        self.calls.append(("reset", int(seed)))
        self._rng = np.random.default_rng(seed)
        self._n = 0

    def _see(self, obs):
        if self.keep_obs:
            self.seen.append({k: np.array(v, copy=True) if isinstance(v, np.ndarray) else v for k, v in obs.items()})
        self._n += 1

    def observe(self, obs):
        self.calls.append(("observe", self._n))
        self._see(obs)

    def act(self, obs):
        self.calls.append(("act", self._n))
        self._see(obs)
        a = np.repeat(HOLD[None], self.horizon, axis=0)
        a[:, 0] = 0.01 * np.arange(self.horizon)
        return PolicyOutput(a, {"gate": float(self._rng.uniform()), "sigma": 0.5, "code": int(self._n % 7)})


class PressingPolicy(FixedChunkPolicy):
    """FixedChunkPolicy moving straight down at full speed: the held part soon presses on the world."""

    def act(self, obs):
        out = super().act(obs)
        out.actions[:, 2] = -1.0
        return out


def overlapping():
    """A policy 'trained' on seed 1000, PegInHole episodes 0-2, and seed 1001 episode 1."""
    draws = [(1000, "tacsim/PegInHole-v0", e) for e in range(3)] + [(1001, "tacsim/PegInHole-v0", 1)]
    return FixedChunkPolicy(training_draws=draws)


def other_sensor():
    """A touch-reading policy whose corpus came from another sensor model than tacsim renders now."""
    p = FixedChunkPolicy()
    p.sensor_model = "0123456789abcdef"
    return p


def analytic_sensor():
    """A touch-reading policy whose corpus came from the shipped sensor's analytic variant (`tacsim generate
    --sensor` a YAML without the calibration line)."""
    from tacsim.gelsight.config import SensorConfig, sensor_model_id
    p = FixedChunkPolicy()
    p.sensor_model = sensor_model_id(SensorConfig())
    return p


def recording():
    """Keeps every observation it is shown (tactile and markers)."""
    return FixedChunkPolicy(keep_obs=True)


def recording_wrist():
    """Reads the wrist camera at 32 px and keeps every observation it is shown."""
    return FixedChunkPolicy(views=("wrist",), camera_size=32, keep_obs=True)


class OpenHand(FixedChunkPolicy):
    """Opens the gripper at once: the held part falls."""

    def act(self, obs):
        out = super().act(obs)
        out.actions[:, :] = 0.0
        out.actions[:, 6] = 1.0
        return out


def open_hand():
    return OpenHand()


def recording_wrist_history(history):
    """recording_wrist that declares it reads the images of only the last ``history`` observations."""
    p = recording_wrist()
    p.image_history = history
    return p


class TargetChunkPolicy(FixedChunkPolicy):
    """Predicts controller targets (PolicyOutput.targets), as the policy family does: query q's chunk moves the
    first observed target along x by 1 mm per step ahead plus 0.4 mm x q, so overlapping chunks disagree by a
    known amount; ``chunks`` keeps what each query returned."""

    targets = True

    def reset(self, seed):
        super().reset(seed)
        self.chunks, self._base = [], None

    def act(self, obs):
        out = super().act(obs)
        if self._base is None:
            self._base = np.asarray(obs["observation.controller_target"], np.float64).copy()
        q = len(self.chunks)
        t = np.zeros((self.horizon, 7))
        t[:, :6] = self._base
        t[:, 0] += 0.001 * (q + np.arange(self.horizon)) + 0.0004 * q
        t[:, 6] = -1.0  # closed on the part
        self.chunks.append(t)
        return PolicyOutput(targets=t, info=out.info)
