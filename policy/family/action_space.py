"""The policy's action space: controller targets it can relate to what it observes (issue 30).

The env's 7-d action is a delta on the impedance controller's *target* (``tacsim.robot.PandaGelSight.apply_action``:
target += a[:3] * max_delta_pos_m, rotation target = Rot(a[3:6] * max_delta_rot_rad) * rotation target,
a[6] the gripper command), and the target is never observed: the state is the TCP pose. In free space the
target stays a few millimetres ahead of the TCP, but in contact it sits force / stiffness away from it (a
press of 3 N is 2 mm at 1500 N/m), so a policy imitating delta actions integrates each of its errors into a
force it cannot see or undo. Here a policy predicts instead, per frame of a chunk:

* the controller target after the action, in ``frame`` ``"base"`` (the default): absolute in the robot base
  frame, position 3 + rotation 6 (the first two columns of R_target, the continuous 6-D representation of
  Zhou et al. 2019 that Diffusion Policy uses for absolute actions); or ``"tcp"``: relative to the TCP observed
  at the chunk's query step (position difference in the base frame, rotation vector of R_target R_tcp^-1);
* the gripper as a bit (1 open, 0 closed), snapped online with hysteresis (``GripperSnap``).

Why "base": replayed open loop through this data path (16-target chunks, 8 executed, q01/q99 normalised and
back; 10 expert draws a task, seeds 7000-7009, tactile 0.25, cameras off), the recorded episodes succeed
9/10 (PegInHole), 9/9 (PlateWiping), 8/10 (PegTransfer) in frame "base" but 3/10, 9/9, 6/10 in frame
"tcp": re-anchoring each chunk on the observed TCP carries every deviation of the physics into all later
targets (the TCP ends 10-18 mm off the recording in 6 PegInHole draws), while absolute targets pull back
to the demonstrated path. A policy closes the loop from what it sees either way; the absolute target is
the one that does not drift when it does not. The absolute rotation is not a rotation vector: that one has
norm pi where the hand points down and flips sign between neighbouring poses, and taken from the hand-down
pose instead it still wraps at +-pi of yaw, which LightbulbScrewing's turns cross twice an episode and where
PegTransfer's draws sit (q01 / q99 of -3.01 / 3.13 rad): a policy would average across the jump. The 6-D
representation has no jump anywhere; ``from_policy_pose`` maps any 6 numbers back to a rotation
(Gram-Schmidt).

An error in a predicted target is not carried to the next chunk, and ``env_action`` turns a target into the
env's delta action using the controller target read at that step (``observation.controller_target``).
``preload`` (target minus TCP) is the state extension that lets a policy see the force it applies
(``policy_state``).

Everything here is pure numpy (batch dimension first); env poses are (..., 6) arrays (xyz m, rotation
vector rad) in the robot base frame, policy poses in frame "base" (..., 9), rotations through scipy's
``Rotation``. The gripper bit is always a chunk entry's last column.
The dataset records ``observation.controller_target`` per frame; ``frame_labels`` and ``policy_state`` are
what the policy family trains on (policy.family.data) and what its runtime builds online (policy.family.runtime).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from policy.family.config import ACTION_DIMS, STATE_DIMS
from tacsim.robot import ControllerConfig

FRAMES = ("base", "tcp")
# Numbers a policy pose has in each frame: xyz + the 6-D rotation ("base"), xyz + a rotation vector ("tcp").
# The sizes live in policy.family.config (the model is built from them); a pose is an action less its gripper bit.
POSE_DIMS = {"base": ACTION_DIMS["target"] - 1, "tcp": ACTION_DIMS["target-tcp"] - 1}
ACTION_DIM = ACTION_DIMS["target"]  # a frame-"base" target and the gripper bit: what the policies predict
# The policy model's normalisation (policy.family.model.PolicyModel._norm): the same formula in numpy.
NORM_EPS = 1e-6
NORM_CLIP = 2.0
EXACT_M = 1e-6  # a replayed controller target within this of the recorded one is the same target


@dataclass(frozen=True)
class ActionSpaceConfig:
    """What a policy predicts and how it becomes an env action.

    Attributes:
        frame: ``"base"`` (the default): absolute targets in the robot base frame, rotations in 6-D;
            ``"tcp"``: relative to the TCP observed at the chunk's query step (see the module docstring for why
            not the default).
        gripper_open_above, gripper_close_below: hysteresis of ``GripperSnap`` on the predicted open
            probability: a closed hand opens only above the first, an open one closes only below the second.
        max_delta_pos_m, max_delta_rot_rad: what an env action of 1 moves the controller target per control
            step (the controller's own defaults, ``tacsim.robot.ControllerConfig``).
    """

    frame: str = "base"
    gripper_open_above: float = 0.7
    gripper_close_below: float = 0.3
    max_delta_pos_m: float = ControllerConfig.max_delta_pos_m
    max_delta_rot_rad: float = ControllerConfig.max_delta_rot_rad

    def __post_init__(self) -> None:
        if self.frame not in FRAMES:
            raise ValueError(f"ActionSpaceConfig.frame must be one of {FRAMES}, got {self.frame!r}")
        if not 0.0 <= self.gripper_close_below <= self.gripper_open_above <= 1.0:
            raise ValueError("ActionSpaceConfig needs 0 <= gripper_close_below <= gripper_open_above <= 1, got "
                             f"{self.gripper_close_below!r} and {self.gripper_open_above!r}")
        for k in ("max_delta_pos_m", "max_delta_rot_rad"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ValueError(f"ActionSpaceConfig.{k} must be a positive number, got {v!r}")

    @classmethod
    def for_controller(cls, controller: ControllerConfig, **kw) -> "ActionSpaceConfig":
        """The config matching a robot's controller (``env.unwrapped.robot.config``)."""
        return cls(max_delta_pos_m=controller.max_delta_pos_m, max_delta_rot_rad=controller.max_delta_rot_rad, **kw)


# -- poses as arrays ---------------------------------------------------------------------------------
def pose_vector(pose) -> np.ndarray:
    """(6,) xyz + rotation vector of a ``tacsim.transforms.Pose``."""
    return np.concatenate([pose.p, pose.rotation.as_rotvec()])


def _rotations(rotvec: np.ndarray) -> Rotation:
    # A copy: broadcast inputs are read-only views with zero strides, which scipy warns about.
    return Rotation.from_rotvec(np.array(rotvec, np.float64).reshape(-1, 3))


def relative_pose(reference: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """``pose`` relative to ``reference``: position difference (base frame) and rotvec of R_pose R_ref^-1.

    Args:
        reference, pose: (..., 6) poses, broadcast against each other.

    Returns:
        (..., 6) float64.
    """
    ref, pose = np.broadcast_arrays(np.asarray(reference, np.float64), np.asarray(pose, np.float64))
    shape = ref.shape
    rot = (_rotations(pose[..., 3:]) * _rotations(ref[..., 3:]).inv()).as_rotvec()
    return np.concatenate([pose[..., :3] - ref[..., :3], rot.reshape(*shape[:-1], 3)], axis=-1)


def compose_pose(reference: np.ndarray, relative: np.ndarray) -> np.ndarray:
    """Inverse of ``relative_pose``: the pose ``relative`` to ``reference``.

    Args:
        reference, relative: (..., 6), broadcast against each other.

    Returns:
        (..., 6) float64 absolute poses.
    """
    ref, rel = np.broadcast_arrays(np.asarray(reference, np.float64), np.asarray(relative, np.float64))
    shape = ref.shape
    rot = (_rotations(rel[..., 3:]) * _rotations(ref[..., 3:])).as_rotvec()
    return np.concatenate([ref[..., :3] + rel[..., :3], rot.reshape(*shape[:-1], 3)], axis=-1)


def to_policy_pose(pose: np.ndarray) -> np.ndarray:
    """(..., 6) poses (xyz, rotation vector) -> frame "base" (..., 9): xyz, the first two columns of R."""
    pose = np.asarray(pose, np.float64)
    m = _rotations(pose[..., 3:]).as_matrix()  # N 3 3
    six = np.concatenate([m[:, :, 0], m[:, :, 1]], axis=1).reshape(*pose.shape[:-1], 6)
    return np.concatenate([pose[..., :3], six], axis=-1)


def from_policy_pose(pose: np.ndarray) -> np.ndarray:
    """Inverse of ``to_policy_pose``: (..., 9) -> (..., 6). Any 6 rotation numbers give a rotation: the two
    columns are orthonormalised (Gram-Schmidt: the first normalised, the second made orthogonal to it), the
    third is their cross product."""
    pose = np.asarray(pose, np.float64)
    six = pose[..., 3:9].reshape(-1, 6)
    a = six[:, :3] / np.maximum(np.linalg.norm(six[:, :3], axis=1, keepdims=True), 1e-12)
    b = six[:, 3:] - np.sum(a * six[:, 3:], axis=1, keepdims=True) * a
    b = b / np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-12)
    m = np.stack([a, b, np.cross(a, b)], axis=2)
    rot = Rotation.from_matrix(m).as_rotvec().reshape(*pose.shape[:-1], 3)
    return np.concatenate([pose[..., :3], rot], axis=-1)


# -- what a policy predicts --------------------------------------------------------------------------
def gripper_bit(gripper_cmd) -> np.ndarray:
    """The env's gripper command (-1 closed .. 1 open) as a bit: 1 where more than half open (> 0).

    The experts command -1 or 1, and LightbulbScrewing's regrasp 0.929 (54 mm of the 56 mm opening): open
    too, which the bit turns into fully open (the oracle still succeeds, docs/policy.md "Action space")."""
    return (np.asarray(gripper_cmd, np.float64) > 0.0).astype(np.float64)


def policy_targets(reference_tcp: np.ndarray, next_target: np.ndarray, gripper_cmd, frame: str = "base") -> np.ndarray:
    """What a policy predicts per frame: the controller target after the action and the gripper bit.

    Args:
        reference_tcp: (..., 6) the TCP the targets are expressed against: for a chunk of H frames queried at
            step q, the TCP observed at q for every entry (shape (N, 1, 6) against targets (N, H, 6)); for
            per-frame labels, each frame's own TCP. Ignored in frame ``"base"`` (shapes still broadcast).
        next_target: (..., 6) the controller target after each frame's action (``robot.target`` after
            ``env.step``).
        gripper_cmd: (...) the env's gripper command of each frame's action, in [-1, 1].
        frame: ``"tcp"`` or ``"base"`` (``ActionSpaceConfig.frame``).

    Returns:
        (..., POSE_DIMS[frame] + 1) float64: target pose (relative, or absolute in frame "base"), gripper bit
        (1 open, 0 closed).
    """
    _check_frame(frame)
    ref, target = np.broadcast_arrays(np.asarray(reference_tcp, np.float64), np.asarray(next_target, np.float64))
    pose = relative_pose(ref, target) if frame == "tcp" else to_policy_pose(target)
    bit = np.broadcast_to(gripper_bit(gripper_cmd), pose.shape[:-1])
    return np.concatenate([pose, bit[..., None]], axis=-1)


def target_pose(reference_tcp: np.ndarray, targets: np.ndarray, frame: str = "base") -> np.ndarray:
    """Inverse of ``policy_targets`` for the pose: the absolute controller target a prediction asks for.

    Args:
        reference_tcp: (..., 6) the TCP observed at the chunk's query step (ignored in frame ``"base"``).
        targets: (..., POSE_DIMS[frame] [+ 1]) predictions (a gripper column after the pose is ignored).
        frame: ``"tcp"`` or ``"base"``.

    Returns:
        (..., 6) float64 target poses in the base frame.
    """
    _check_frame(frame)
    t = np.asarray(targets, np.float64)[..., :POSE_DIMS[frame]]
    if frame == "base":
        pose = from_policy_pose(t)
        lead = np.broadcast_shapes(pose.shape[:-1], np.shape(reference_tcp)[:-1])
        return np.broadcast_to(pose, (*lead, 6)).copy()
    return compose_pose(reference_tcp, t)


def chunk_indices(n_frames: int, query_steps, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """Frame indices (Q, H) of the chunk queried at each step, clamped to the last frame, and the padding mask.

    The trainer's chunks (``policy.family.data.PolicyData.chunk_rows``) repeat an episode's last frame the
    same way.
    """
    q = np.asarray(query_steps, np.int64).reshape(-1)
    steps = q[:, None] + np.arange(int(horizon))[None]
    return np.minimum(steps, n_frames - 1), steps > n_frames - 1


def chunk_targets(tcp_pose: np.ndarray, next_target: np.ndarray, gripper_cmd, query_steps, horizon: int,
                  frame: str = "base") -> np.ndarray:
    """Chunks of policy targets of one episode, each relative to the TCP observed at its query step.

    Args:
        tcp_pose: (T, 6) TCP observed at each step (before the step's action).
        next_target: (T, 6) controller target after each step's action.
        gripper_cmd: (T,) gripper command of each step's action.
        query_steps: (Q,) steps a chunk is queried at.
        horizon: H, entries per chunk (past the episode's end: its last frame repeated).
        frame: ``"tcp"`` or ``"base"``.

    Returns:
        (Q, H, POSE_DIMS[frame] + 1) float64.
    """
    tcp, target = np.asarray(tcp_pose, np.float64), np.asarray(next_target, np.float64)
    idx, _ = chunk_indices(len(tcp), query_steps, horizon)
    q = idx[:, 0]
    return policy_targets(tcp[q][:, None], target[idx], np.asarray(gripper_cmd, np.float64)[idx], frame)


def preload(tcp_pose: np.ndarray, target_pose: np.ndarray) -> np.ndarray:
    """Controller target minus TCP: the state extension that lets a policy see the force it applies.

    The impedance controller pulls the TCP toward its target with pos_stiffness_n_per_m x the position part
    (N) and rot_stiffness_nm_per_rad x the rotation part (N m): pressing down on a surface, the target is
    below the TCP (negative z), and that spring force is what the robot applies to the world (at rest).

    Args:
        tcp_pose, target_pose: (..., 6), broadcast.

    Returns:
        (..., 6) float64: position difference (m, base frame), rotvec of R_target R_tcp^-1 (rad).
    """
    return relative_pose(tcp_pose, target_pose)


STATE_DIM = STATE_DIMS["target"]  # policy_state: TCP (3 + 6-D rotation) + gripper width (1) + preload (6)


def policy_state(state: np.ndarray, controller_target: np.ndarray) -> np.ndarray:
    """The policy's state: the env's ``observation.state`` with its rotation in 6-D, plus the preload.

    Args:
        state: (..., 7) TCP xyz, TCP rotation vector, gripper opening (m): ``observation.state``.
        controller_target: (..., 6) ``observation.controller_target`` of the same frame.

    Returns:
        (..., 16) float64: TCP xyz, the first two columns of R_tcp, gripper opening, preload (6: position
        difference, rotation vector of R_target R_tcp^-1, small in any pose).
    """
    s = np.asarray(state, np.float64)
    tcp = s[..., :6]
    return np.concatenate([to_policy_pose(tcp), s[..., 6:7], preload(tcp, controller_target)], axis=-1)


def frame_labels(controller_target: np.ndarray, action: np.ndarray) -> np.ndarray:
    """Per-frame policy targets (frame "base") of one recorded episode: the controller target after each
    frame's action and its gripper bit.

    Frame t's action leaves the target that frame t + 1 observes; the episode's last frame holds still (the
    factory stores it with a zero-delta action), so its target is its own.

    Args:
        controller_target: (T, 6) ``observation.controller_target`` (before each frame's action).
        action: (T, 7) the frame's env action (only its gripper command is read).

    Returns:
        (T, ACTION_DIM) float64.
    """
    c = np.asarray(controller_target, np.float64)
    after = np.concatenate([c[1:], c[-1:]], axis=0)
    return np.concatenate([to_policy_pose(after), gripper_bit(np.asarray(action)[:, 6])[:, None]], axis=1)


# -- back to the env ---------------------------------------------------------------------------------
def env_action(desired_target: np.ndarray, current_target: np.ndarray, gripper_bit_value,
               config: ActionSpaceConfig | None = None) -> np.ndarray:
    """The env action that moves the controller target from ``current_target`` to ``desired_target``.

    Inverts ``PandaGelSight.apply_action`` (target + a[:3] x max_delta_pos_m; Rot(a[3:6] x max_delta_rot_rad)
    x rotation target): exact when unclipped. A step further than one action's reach is clipped as the
    experts clip (``tasks.base.action_towards``): the position part to norm 1, the rotation part to norm 1,
    each keeping its direction. The env also keeps its target within 2 cm / 0.4 rad of the TCP
    (``set_target``); that clamp is the env's, applied after this.

    Args:
        desired_target: (..., 6) target pose to reach (base frame).
        current_target: (..., 6) the controller target now (``robot.target``), broadcast.
        gripper_bit_value: (...) 1 open, 0 closed (anything >= 0.5 is open).
        config: the action scaling (default: the controller's defaults).

    Returns:
        (..., 7) float64 env action: position and rotation parts in [-1, 1], gripper +1 open / -1 closed.
    """
    c = config or ActionSpaceConfig()
    d = relative_pose(current_target, desired_target)
    dp = d[..., :3] / c.max_delta_pos_m
    dr = d[..., 3:] / c.max_delta_rot_rad
    dp = dp / np.maximum(1.0, np.linalg.norm(dp, axis=-1, keepdims=True))
    dr = dr / np.maximum(1.0, np.linalg.norm(dr, axis=-1, keepdims=True))
    bit = np.broadcast_to(np.asarray(gripper_bit_value, np.float64), d.shape[:-1])
    grip = np.where(bit >= 0.5, 1.0, -1.0)
    return np.concatenate([dp, dr, grip[..., None]], axis=-1)


class GripperSnap:
    """The gripper bit from a policy's continuous open probability, with hysteresis (one per env).

    A sampled (flow-matching or diffusion) output for a binary target scatters around the 0 or 1 it learned;
    read through one threshold, a closed hand whose output wanders across it re-opens mid-task and drops the
    part. With two thresholds the bit changes only on a decisive output: closed -> open above
    ``gripper_open_above``, open -> closed below ``gripper_close_below``; in between (and on NaN) it keeps its
    state. The first output after ``reset()`` is read at the band's middle.

    Args:
        config: thresholds (``ActionSpaceConfig``).

    Call with a scalar (returns an int) or an (N,) array of N envs (returns an int array).
    """

    def __init__(self, config: ActionSpaceConfig | None = None):
        self.config = config or ActionSpaceConfig()
        self._open: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the state (a new episode)."""
        self._open = None

    def copy(self) -> "GripperSnap":
        """A snap in the same state (to read a chunk ahead without advancing this one)."""
        out = GripperSnap(self.config)
        out._open = None if self._open is None else np.array(self._open, copy=True)
        return out

    def __call__(self, p_open):
        c = self.config
        p = np.asarray(p_open, np.float64)
        if self._open is None or self._open.shape != p.shape:
            self._open = p >= 0.5 * (c.gripper_open_above + c.gripper_close_below)
        self._open = np.where(p > c.gripper_open_above, True, np.where(p < c.gripper_close_below, False, self._open))
        bits = self._open.astype(np.int64)
        return int(bits) if bits.ndim == 0 else bits


# -- per-task normalisation --------------------------------------------------------------------------
def quantile_stats(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q01 and q99 per dimension over every leading axis (linear interpolation, as torch.quantile)."""
    x = np.asarray(x, np.float64)
    flat = x.reshape(-1, x.shape[-1])
    lo, hi = np.quantile(flat, [0.01, 0.99], axis=0)
    return lo, hi


def normalize(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """2 (x - q01) / (q99 - q01) - 1, clipped to [-2, 2]: the policy model's normalisation. A constant
    dimension (q01 == q99) maps to -1 and comes back exactly."""
    return np.clip(2.0 * (np.asarray(x, np.float64) - lo) / np.maximum(hi - lo, NORM_EPS) - 1.0, -NORM_CLIP, NORM_CLIP)


def unnormalize(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Inverse of ``normalize`` (inside its clip)."""
    return (np.asarray(x, np.float64) + 1.0) / 2.0 * np.maximum(hi - lo, NORM_EPS) + lo


def _check_frame(frame: str) -> None:
    if frame not in FRAMES:
        raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")
