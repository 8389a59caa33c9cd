"""The sim's privileged state as an auxiliary training target (issue 30, requirement 4).

A vision-only policy must find a 0.4 mm clearance hole from 80 px cameras; trained on actions alone, its
ResNet learns where things are only as far as the action loss asks. The simulator knows the answer: where
the task's fixture (the hole board, the socket) and its part (the peg, the plug) are relative to the hand.
Predicting that from the image features, as a second loss beside the action's, is the stand-in for what
the paper's pre-trained VLM brings (a visual encoder that already localises objects). It is a training
target only: nothing privileged is an input, at training or at evaluation.

    privileged (N, 6) float: the fixture's and the part's position minus the TCP's, in the robot base frame (m)

The positions come from the dataset's pose record (randomization.dataset.pose_record: every drawn entity's
world pose per frame, filed under the names the task loads its objects with, ``Task.scene_objects``), the TCP's
from ``observation.state`` (xyz in the base frame). A task that swaps in a clearance copy of its fixture
(tasks.clearance) draws only the active copy; the visible one is the fixture. Pure numpy.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

PRIVILEGED_DIM = 6
ROBOT_BASE = "robot/-1"
_POSE_WIDTH = 7  # x y z qw qx qy qz (tacsim.scene_record)


class PrivilegedStateError(ValueError):
    """The privileged target cannot be read from a corpus (no pose record, or the task's objects are not in it)."""


def _base_link(name: str, entities) -> list[int]:
    """Indices of the entities that are the base link of `name` or of one of its clearance copies."""
    out = []
    for i, e in enumerate(entities):
        body, _, link = e.rpartition("/")
        if link == "-1" and (body == name or body.startswith(f"{name}_clearance_")):
            out.append(i)
    return out


def _positions(states: np.ndarray, index: int) -> np.ndarray:
    return states[:, index * _POSE_WIDTH:index * _POSE_WIDTH + 3].astype(np.float64)


def object_positions(layout, states: np.ndarray, name: str) -> np.ndarray:
    """(N, 3) world position of object `name`'s base link per frame (its visible copy where it has several)."""
    states = np.asarray(states)
    idx = _base_link(name, layout.entities)
    if not idx:
        raise PrivilegedStateError(f"the pose record has no entity {name!r}/-1 (it has {', '.join(layout.entities)})")
    if len(idx) == 1:
        return _positions(states, idx[0])
    drawing = len(layout.entities) - len(layout.cameras)
    at = len(layout.entities) * _POSE_WIDTH
    vis = np.stack([states[:, at + i] for i in idx], 1) if max(idx) < drawing else None
    if vis is None:
        raise PrivilegedStateError(f"{name!r} has {len(idx)} copies and no visibility to tell the active one")
    pick = np.argmax(vis > 0.5, axis=1)
    pos = np.stack([_positions(states, i) for i in idx], 1)  # N copies 3
    return pos[np.arange(len(states)), pick]


def privileged_targets(layout, states: np.ndarray, tcp_base: np.ndarray, scene_objects: tuple[str, str]) -> np.ndarray:
    """(N, 6) float32: the fixture's and the part's positions minus the TCP's, in the robot base frame.

    Args:
        layout, states: one episode's pose record (pose_record.PoseTrack's layout and (N, width) states).
        tcp_base: (N, 3) TCP positions in the base frame (observation.state[:, :3]).
        scene_objects: the task's (fixture, part) names (tasks.base.Task.scene_objects).
    """
    states = np.asarray(states)
    tcp = np.asarray(tcp_base, np.float64).reshape(len(states), 3)
    if len(scene_objects) != 2:
        raise PrivilegedStateError(f"a task names its (fixture, part) in scene_objects, got {scene_objects!r}")
    if ROBOT_BASE not in layout.entities:
        raise PrivilegedStateError(f"the pose record has no {ROBOT_BASE!r} to put the objects in the base frame")
    b = layout.entities.index(ROBOT_BASE)
    base_p = _positions(states, b)
    q = states[:, b * _POSE_WIDTH + 3:b * _POSE_WIDTH + 7].astype(np.float64)  # qw qx qy qz
    base_r = Rotation.from_quat(q[:, [1, 2, 3, 0]])
    out = [base_r.inv().apply(object_positions(layout, states, n) - base_p) - tcp for n in scene_objects]
    return np.concatenate(out, axis=1).astype(np.float32)
