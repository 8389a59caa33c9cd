"""Rigid transforms with one quaternion convention: Pose stores (w, x, y, z) like SAPIEN; PyBullet's
(x, y, z, w) is converted at the boundary (`q_xyzw`, `from_xyzw`).

Composition, inversion and point transforms use plain quaternion arithmetic: scipy's Rotation costs
tens of microseconds per call, and poses are composed for every link and camera after every step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (w, x, y, z) quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def _cross(u, v: np.ndarray) -> np.ndarray:
    # np.cross spends most of its time on axis bookkeeping for 3-vectors; spell it out.
    ux, uy, uz = u
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([uy * z - uz * y, uz * x - ux * z, ux * y - uy * x], axis=-1)


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors (..., 3) by a unit (w, x, y, z) quaternion."""
    u = q[1:]
    t = 2.0 * _cross(u, v)
    return v + q[0] * t + _cross(u, t)


@dataclass(frozen=True)
class Pose:
    p: np.ndarray = field(default_factory=lambda: np.zeros(3))
    q: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))  # w, x, y, z

    def __post_init__(self) -> None:
        object.__setattr__(self, "p", np.asarray(self.p, np.float64).reshape(3))
        q = np.asarray(self.q, np.float64).reshape(4)
        object.__setattr__(self, "q", q / np.sqrt(q @ q))

    @classmethod
    def from_xyzw(cls, p, q_xyzw) -> "Pose":
        x, y, z, w = q_xyzw
        return cls(p, [w, x, y, z])

    @classmethod
    def from_rotation(cls, p, rot: Rotation) -> "Pose":
        return cls.from_xyzw(p, rot.as_quat())

    @property
    def q_xyzw(self) -> np.ndarray:
        return np.array([self.q[1], self.q[2], self.q[3], self.q[0]])

    @property
    def rotation(self) -> Rotation:
        return Rotation.from_quat(self.q_xyzw)

    @property
    def matrix(self) -> np.ndarray:
        w, x, y, z = self.q
        m = np.eye(4)
        m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
        m[:3, 3] = self.p
        return m

    def __mul__(self, other: "Pose") -> "Pose":
        return Pose(self.p + quat_rotate(self.q, other.p), quat_mul(self.q, other.q))

    def inv(self) -> "Pose":
        qi = self.q * np.array([1.0, -1.0, -1.0, -1.0])
        return Pose(-quat_rotate(qi, self.p), qi)

    def apply(self, points) -> np.ndarray:
        return quat_rotate(self.q, np.asarray(points, np.float64)) + self.p
