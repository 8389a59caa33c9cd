"""Distances between sets of convex parts, measured by PyBullet itself (collision margin 1 um, as
``loaders.load_pybullet`` sets it).

PyBullet is the physics truth of this project, so the clearances recorded in the meta are what its
narrow phase reports between the very hulls that the URDF carries. Each hull becomes its own static
body (a single convex shape, whose margin ``changeDynamics`` can set; see ``loaders.py``).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .loaders import PYBULLET_COLLISION_MARGIN_M

MM = 1e-3


def min_gap_mm(hulls_a: Sequence[Any], hulls_b: Sequence[Any], offset_b_mm: Sequence[float] = (0, 0, 0),
               search_mm: float = 20.0) -> float:
    """Smallest distance (mm, negative = penetration) between two sets of convex hulls (mm), with
    set b translated by ``offset_b_mm``. Returns +inf if nothing is within ``search_mm``."""
    import pybullet as pb

    cid = pb.connect(pb.DIRECT)
    try:
        def bodies(hulls, offset):
            ids = []
            for h in hulls:
                shape = pb.createCollisionShape(pb.GEOM_MESH, vertices=(np.asarray(h.vertices) * MM).tolist(),
                                                physicsClientId=cid)
                body = pb.createMultiBody(0.0, shape, basePosition=(np.asarray(offset, float) * MM).tolist(),
                                          physicsClientId=cid)
                pb.changeDynamics(body, -1, collisionMargin=PYBULLET_COLLISION_MARGIN_M, physicsClientId=cid)
                ids.append(body)
            return ids

        a = bodies(hulls_a, (0.0, 0.0, 0.0))
        b = bodies(hulls_b, offset_b_mm)
        best = np.inf
        for i in a:
            for j in b:
                for pt in pb.getClosestPoints(i, j, search_mm * MM, physicsClientId=cid):
                    best = min(best, pt[8] / MM)
        return float(best)
    finally:
        pb.disconnect(cid)
