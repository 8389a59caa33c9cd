"""Rigid transforms with one quaternion convention: Pose stores (w, x, y, z) like SAPIEN; PyBullet's
(x, y, z, w) is converted at the boundary (`q_xyzw`, `from_xyzw`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation


def _vec(v) -> np.ndarray:
    return np.asarray(v, np.float64).reshape(3)


@dataclass(frozen=True)
class Pose:
    p: np.ndarray = field(default_factory=lambda: np.zeros(3))
    q: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))  # w, x, y, z

    def __post_init__(self) -> None:
        object.__setattr__(self, "p", _vec(self.p))
        q = np.asarray(self.q, np.float64).reshape(4)
        object.__setattr__(self, "q", q / np.linalg.norm(q))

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
        m = np.eye(4)
        m[:3, :3] = self.rotation.as_matrix()
        m[:3, 3] = self.p
        return m

    def __mul__(self, other: "Pose") -> "Pose":
        r = self.rotation
        return Pose.from_rotation(self.p + r.apply(other.p), r * other.rotation)

    def inv(self) -> "Pose":
        r = self.rotation.inv()
        return Pose.from_rotation(-r.apply(self.p), r)

    def apply(self, points) -> np.ndarray:
        return self.rotation.apply(np.asarray(points, np.float64)) + self.p
