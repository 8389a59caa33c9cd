"""A synthetic CMP corpus in the dataset layout, in seconds: for tests and benchmarks, not for claims.

Each episode: the end effector descends (a bright square grows in the wrist view), touches at a
random time, presses while moving sideways, then lifts. The tactile frame is a background plus
sensor noise in free space; in contact a Gaussian blob at a random offset (not visible to the camera)
whose depth follows the press. So vision predicts *when* contact happens but not *where* on the gel:
the ingredients of the CMP's claims (high sigma in contact, many codes in contact, one in free space).

The columns mimic a factory corpus: `contact.environment` is 1 while the blob touches (the label of
contact versus free space) and the sensor's own `contact` flag is 1 in every frame (in the factory
the grasped object presses on the gel throughout), so nothing downstream can lean on it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from randomization.dataset import layout
from randomization.dataset.writer import EpisodeRecord, finalize, write_shard


def synthetic_features(camera: int, tactile_hw: tuple[int, int], views=("wrist",),
                       environment_contact: bool = True, controller_target: bool = True) -> list[layout.Feature]:
    th, tw = tactile_hw
    return [layout.Feature("observation.state", "float32", (7,)),
            layout.Feature("action", "float32", (7,)),
            layout.Feature("observation.previous_action", "float32", (7,)),
            *([layout.Feature("observation.controller_target", "float32", (6,))] if controller_target else []),
            layout.Feature("phase", "int64", (1,)),
            layout.Feature("contact", "int64", (1,)),
            *([layout.Feature("contact.environment", "int64", (1,))] if environment_contact else []),
            layout.Feature("observation.tactile.normal_force", "float32", (1,)),
            *[layout.Feature(f"observation.images.{v}", "video", (camera, camera, 3)) for v in views],
            layout.Feature("observation.tactile.image", "video", (th, tw, 3))]


def synthetic_episode(rng: np.random.Generator, index: int, task: int, length: int, camera: int,
                      tactile_hw: tuple[int, int], views=("wrist",), background=None, led_gain=1.0) -> EpisodeRecord:
    th, tw = tactile_hw
    t = np.arange(length)
    t_touch = int(rng.integers(length // 3, length // 2))
    t_lift = int(rng.integers(int(length * 0.75), length - 2))
    contact = ((t >= t_touch) & (t < t_lift)).astype(np.int64)
    z = np.where(t < t_touch, 1.0 - t / t_touch, 0.0)
    z = np.where(t >= t_lift, (t - t_lift) / length, z)
    depth = np.where(contact == 1, np.minimum(1.0, (t - t_touch + 1) / 5.0), 0.0)
    x = np.cumsum(np.where(contact == 1, rng.normal(0.02, 0.01, length), 0.0))
    state = np.zeros((length, 7), np.float32)
    state[:, 0], state[:, 2] = x, z
    action = np.diff(state, axis=0, append=state[-1:]).astype(np.float32)
    prev = np.concatenate([np.zeros((1, 7), np.float32), action[:-1]])
    # The controller target leads the state by the previous action and sits 2 mm below it in contact (a
    # press): what a policy's preload reads.
    ctrl = state[:, :6] + prev[:, :6]
    ctrl[:, 2] -= 0.002 * contact
    phase = np.select([t < t_touch - 6, t < t_touch, t < t_touch + 3, t < t_lift], [0, 1, 2, 3], 4)
    bg = (np.array([90, 110, 140], np.float32) if background is None else np.asarray(background, np.float32))
    yy, xx = np.mgrid[0:th, 0:tw]
    cy, cx = rng.uniform(0.3, 0.7) * th, rng.uniform(0.3, 0.7) * tw
    tact = np.empty((length, th, tw, 3), np.uint8)
    cams = {v: np.empty((length, camera, camera, 3), np.uint8) for v in views}
    for k in range(length):
        img = np.broadcast_to(bg, (th, tw, 3)).astype(np.float32) * led_gain
        if contact[k]:
            cxk = cx + x[k] * tw * 0.5
            blob = np.exp(-((yy - cy) ** 2 + (xx - cxk) ** 2) / (2 * (0.12 * th) ** 2))
            img = img + depth[k] * blob[..., None] * np.array([80, -40, 60]) * (1 + task * 0.5)
        img += rng.normal(0, 2.0, img.shape)
        tact[k] = np.clip(img, 0, 255).astype(np.uint8)
        for v in views:
            c = np.full((camera, camera, 3), 30, np.float32)
            half = int(camera * (0.1 + 0.3 * (1 - z[k])))
            m = camera // 2
            c[m - half:m + half, m - half:m + half] = [200, 180 - 60 * task, 120]
            cams[v][k] = np.clip(c + rng.normal(0, 3, c.shape), 0, 255).astype(np.uint8)
    frames = {"observation.state": state, "action": action, "observation.previous_action": prev,
              "observation.controller_target": ctrl.astype(np.float32),
              "phase": phase[:, None].astype(np.int64), "contact": np.ones((length, 1), np.int64),
              "contact.environment": contact[:, None],
              "observation.tactile.normal_force": (depth * 5)[:, None].astype(np.float32),
              "observation.tactile.image": tact, **{f"observation.images.{v}": cams[v] for v in views}}
    return EpisodeRecord(index, task, f"synthetic task {task}", frames, {"success": True})


def make_synthetic_corpus(root: str | Path, episodes: int = 4, length: int = 40, camera: int = 32,
                          tactile_hw: tuple[int, int] = (48, 64), tasks: int = 2, seed: int = 0, views=("wrist",),
                          background=None, led_gain: float = 1.0, fps: float = 10.0,
                          environment_contact: bool = True, controller_target: bool = True) -> Path:
    """Write a small synthetic corpus (one shard per task) and finalize it; returns the root.

    environment_contact=False leaves out the `contact.environment` column, controller_target=False the
    `observation.controller_target` one, as in corpora written before the factory recorded them.
    """
    root = Path(root)
    rng = np.random.default_rng(seed)
    feats = synthetic_features(camera, tactile_hw, views, environment_contact, controller_target)
    ep = 0
    for task in range(tasks):
        recs = []
        for _ in range(episodes):
            recs.append(synthetic_episode(rng, ep, task, length, camera, tactile_hw, views, background, led_gain))
            ep += 1
        for r in recs:
            r.frames = {f.key: r.frames[f.key] for f in feats}
        write_shard(root, task, recs, feats, fps, {"synthetic": True})
    finalize(root)
    return root
