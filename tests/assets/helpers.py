"""Helpers shared by the asset tests (PyBullet worlds, distances, hull read-back)."""

from __future__ import annotations

import contextlib

import numpy as np

MM = 1e-3


@contextlib.contextmanager
def bullet(gravity: bool = True, ground: bool = True):
    """A fresh PyBullet DIRECT client (240 Hz), optionally with gravity and a ground plane at z = 0."""
    import pybullet as pb

    cid = pb.connect(pb.DIRECT)
    try:
        pb.setPhysicsEngineParameter(fixedTimeStep=1 / 240, deterministicOverlappingPairs=1, physicsClientId=cid)
        if gravity:
            pb.setGravity(0, 0, -9.81, physicsClientId=cid)
        if ground:
            plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
            pb.createMultiBody(0, plane, physicsClientId=cid)
        yield cid
    finally:
        pb.disconnect(cid)


def min_distance_mm(a: int, b: int, cid: int, search_mm: float = 20.0) -> float:
    """Smallest PyBullet closest-point distance between any links of bodies a and b (mm)."""
    import pybullet as pb

    pts = pb.getClosestPoints(a, b, search_mm * MM, physicsClientId=cid)
    return min((p[8] / MM for p in pts), default=np.inf)


def world_hulls_mm(asset, position_mm, yaw_rad: float = 0.0) -> list[np.ndarray]:
    """Vertices (mm, world) of every convex part of ``asset`` with its asset frame at the given pose,
    read back from the cached collision OBJ files."""
    from scipy.spatial.transform import Rotation

    r_world = Rotation.from_euler("z", yaw_rad).as_matrix()
    out = []
    for link in asset.links:
        lp, lq = asset.link_in_asset(link)
        r_link = Rotation.from_quat(lq).as_matrix()
        for v in asset.hulls(link):
            v_asset = v @ r_link.T + lp
            out.append((v_asset @ r_world.T) / MM + np.asarray(position_mm, float))
    return out
