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
    # Python floats: arithmetic on NumPy scalars costs ~10x more per operation, and a pose product
    # is composed for every link, camera and expert query of every step. Same operation order, so
    # the results are bit-identical to the array version this replaced.
    aw, ax, ay, az = a.tolist() if isinstance(a, np.ndarray) else a
    bw, bx, by, bz = b.tolist() if isinstance(b, np.ndarray) else b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def _cross(u, v: np.ndarray) -> np.ndarray:
    # np.cross spends most of its time on axis bookkeeping for 3-vectors; spell it out.
    ux, uy, uz = u
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([uy * z - uz * y, uz * x - ux * z, ux * y - uy * x], axis=-1)


def _rotate_one(q, v) -> list:
    """quat_rotate for one vector, in Python floats (same operations, same order)."""
    w, ux, uy, uz = q
    x, y, z = v
    tx, ty, tz = 2.0 * (uy * z - uz * y), 2.0 * (uz * x - ux * z), 2.0 * (ux * y - uy * x)
    return [x + w * tx + (uy * tz - uz * ty), y + w * ty + (uz * tx - ux * tz), z + w * tz + (ux * ty - uy * tx)]


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors (..., 3) by a unit (w, x, y, z) quaternion."""
    v = np.asarray(v, np.float64)
    if v.ndim == 1:
        return np.array(_rotate_one(np.asarray(q, np.float64).tolist(), v.tolist()))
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
