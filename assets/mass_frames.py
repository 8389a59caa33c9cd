"""A link's mass properties and frame: total mass, centre of mass and inertia from its pieces, the link
frame at the centre of mass (principal axes only where the inertia is far from diagonal), and the
rotation conversions the URDF and meta.json record."""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import AssetError

# Above this ratio of off-diagonal to diagonal inertia a link frame takes the principal axes;
# below it the (tiny) products of inertia are dropped and the link keeps the asset's axes.
OFFDIAG_LIMIT = 0.02


def rotation_rpy(rot: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (extrinsic xyz, radians) of a rotation matrix, as the URDF writes it."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(rot).as_euler("xyz")


def rotation_quat_xyzw(rot: np.ndarray) -> np.ndarray:
    """The quaternion (x, y, z, w) of a rotation matrix."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(rot).as_quat()


def mass_props(meshes: list[Any], masses_g: list[float]) -> tuple[float, np.ndarray, np.ndarray]:
    """Total mass (kg), centre of mass (mm) and inertia about it (kg mm^2, asset axes)."""
    total = sum(masses_g) * 1e-3
    if total <= 0:
        raise AssetError("link mass must be positive")
    coms, inertias, ms = [], [], []
    for mesh, m_g in zip(meshes, masses_g):
        m = m_g * 1e-3
        mesh = mesh.copy()
        mesh.density = m / mesh.volume
        coms.append(np.asarray(mesh.center_mass, float))
        inertias.append(np.asarray(mesh.moment_inertia, float))
        ms.append(m)
    com = sum(m * c for m, c in zip(ms, coms)) / total
    inertia = np.zeros((3, 3))
    for m, c, i in zip(ms, coms, inertias):
        d = c - com
        inertia += i + m * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    return total, com, inertia


def link_frame(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(rotation of the link frame in the asset frame, its diagonal inertia, the off-diagonal ratio): the
    principal axes above OFFDIAG_LIMIT, else the asset's axes with the (tiny) products of inertia dropped."""
    diag = np.diag(inertia)
    off = np.abs(inertia - np.diag(diag)).max() / max(diag.max(), 1e-18)
    if off > OFFDIAG_LIMIT:
        evals, evecs = np.linalg.eigh(inertia)
        if np.linalg.det(evecs) < 0:
            evecs[:, 0] = -evecs[:, 0]
        rot, diag = evecs, evals
    else:
        rot = np.eye(3)
    return rot, diag, off
