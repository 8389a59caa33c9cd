"""ACT-style temporal ensembling of controller-target chunks (Zhao et al. 2023, "ALOHA/ACT").

With ensembling the policy is queried at every control step. Each query predicts a chunk of H targets for
the steps t .. t+H-1; the target executed at step t is the weighted mean of every prediction made for t
by the chunks of the last H queries, with weight exp(-decay * i) where i = 0 is the *oldest* of them (as
ACT: a small decay keeps the older, already-committed plans in charge, so one noisy sample cannot jerk
the arm; a large one follows the newest query).

Why it helps here: an open-loop chunk crosses the moment of first contact unchanged (the arm keeps
descending for the rest of the chunk while the part presses on the board), while a query every step sees
the contact at once; averaging the overlapping predictions keeps that reactivity without the jitter of
executing a fresh stochastic sample each step.

The entries are base-frame targets as ``PolicyOutput.targets`` holds them: xyz (m), rotation vector (rad),
gripper bit. Positions are averaged linearly, rotations with the weighted quaternion mean
(``scipy.spatial.transform.Rotation.mean``); the gripper bit is the newest query's, since the policy's
hysteresis snap already ran on it (an average of bits would re-introduce the dithering the snap removes).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from scipy.spatial.transform import Rotation


class TemporalEnsemble:
    """The per-step target from the overlapping chunks of the last ``horizon`` queries.

    Args:
        horizon: entries a chunk holds (H); a chunk made at step s predicts s .. s+H-1.
        decay: m in exp(-m i), i = 0 the oldest prediction for the step; >= 0 (0: a plain mean).
    """

    def __init__(self, horizon: int, decay: float):
        if not (isinstance(horizon, int) and horizon >= 1):
            raise ValueError(f"horizon must be an integer >= 1, got {horizon!r}")
        if not (math.isfinite(decay) and decay >= 0):
            raise ValueError(f"the ensemble decay must be a finite number >= 0, got {decay!r}")
        self.horizon, self.decay = int(horizon), float(decay)
        self._chunks: deque[tuple[int, np.ndarray]] = deque()

    def reset(self) -> None:
        self._chunks.clear()

    def add(self, step: int, targets: np.ndarray) -> None:
        """Record the chunk queried at ``step`` ((>= 1, 7) targets; only the first ``horizon`` are used)."""
        t = np.asarray(targets, np.float64)
        if t.ndim != 2 or t.shape[1] != 7 or len(t) < 1:
            raise ValueError(f"a chunk of targets must have shape (H, 7), got {t.shape}")
        self._chunks.append((int(step), t[:self.horizon]))
        while self._chunks and self._chunks[0][0] + len(self._chunks[0][1]) <= step:
            self._chunks.popleft()

    def target(self, step: int) -> np.ndarray:
        """The ensembled (7,) target for ``step``: the newest query's chunk must cover it."""
        preds = [c[step - s] for s, c in self._chunks if 0 <= step - s < len(c)]  # oldest first
        if not preds or self._chunks[-1][0] > step:
            raise ValueError(f"no chunk covers step {step}: query the policy at this step first")
        p = np.stack(preds)
        w = np.exp(-self.decay * np.arange(len(p)))
        w /= w.sum()
        xyz = (w[:, None] * p[:, :3]).sum(axis=0)
        rot = Rotation.from_rotvec(p[:, 3:6]).mean(weights=w).as_rotvec()
        return np.concatenate([xyz, rot, p[-1, 6:7]])
