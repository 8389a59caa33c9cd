"""Load built assets into PyBullet and SAPIEN at a pose given in the *asset frame*.

PyBullet divergences handled here (see ``build.py`` for the file layout that makes them work):

* the URDF importer gives every convex hull a 1 mm collision margin, which would close the
  sub-millimetre clearances; ``load_pybullet`` sets it to ``PYBULLET_COLLISION_MARGIN_M`` (1 um) on
  the base (possible because the base has exactly one collision shape with no offset; child links
  collide as box primitives, whose faces the margin does not move). Not 0: with a zero margin
  Bullet's ray casts miss convex hulls entirely (contacts still work);
* PyBullet recomputes inertia from the collision AABB unless ``URDF_USE_INERTIA_FROM_FILE`` is
  passed; it always is;
* a PyBullet base pose is the base link's inertial frame, which here is the URDF link frame
  (the centre of mass); ``asset_to_base`` / ``base_to_asset`` convert to and from the asset frame.

SAPIEN reads the same URDF; ``load_multiple_collisions_from_file`` makes it split the collision OBJ
into its convex parts (otherwise it would hull the whole file).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

PYBULLET_COLLISION_MARGIN_M = 1e-6


def _mat(q: Sequence[float]) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(np.asarray(q, float)).as_matrix()


def _quat(m: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(m).as_quat()


def asset_to_base(asset: Any, position_m: Sequence[float], orientation_xyzw: Sequence[float] = (0, 0, 0, 1)
                  ) -> tuple[list[float], list[float]]:
    """World pose of the root link frame (PyBullet's base pose) from the world pose of the asset frame."""
    lp, lq = asset.link_in_asset()
    r = _mat(orientation_xyzw)
    pos = np.asarray(position_m, float) + r @ lp
    return pos.tolist(), _quat(r @ _mat(lq)).tolist()


def base_to_asset(asset: Any, position_m: Sequence[float], orientation_xyzw: Sequence[float]
                  ) -> tuple[list[float], list[float]]:
    """World pose of the asset frame from PyBullet's base pose (root link frame)."""
    lp, lq = asset.link_in_asset()
    r_link = _mat(lq)
    r_world = _mat(orientation_xyzw) @ r_link.T
    pos = np.asarray(position_m, float) - r_world @ lp
    return pos.tolist(), _quat(r_world).tolist()


def load_pybullet(asset: Any, position_m: Sequence[float] = (0, 0, 0),
                  orientation_xyzw: Sequence[float] = (0, 0, 0, 1), *, fixed_base: bool = False,
                  client: int = 0, margin_m: float = PYBULLET_COLLISION_MARGIN_M, flags: int = 0) -> int:
    """Load ``asset`` (a ``BuiltAsset``) into PyBullet with its asset frame at the given world pose.

    Returns:
        The PyBullet body id.
    """
    import pybullet as pb

    pos, orn = asset_to_base(asset, position_m, orientation_xyzw)
    body = pb.loadURDF(str(asset.urdf), pos, orn, useFixedBase=fixed_base,
                       flags=flags | pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
    for link in range(-1, pb.getNumJoints(body, physicsClientId=client)):
        pb.changeDynamics(body, link, collisionMargin=margin_m, physicsClientId=client)
    return body


def pybullet_link_index(body: int, link_name: str, client: int = 0) -> int:
    """PyBullet link index (-1 for the base) of a named link."""
    import pybullet as pb

    if pb.getBodyInfo(body, physicsClientId=client)[0].decode() == link_name:
        return -1
    for j in range(pb.getNumJoints(body, physicsClientId=client)):
        if pb.getJointInfo(body, j, physicsClientId=client)[12].decode() == link_name:
            return j
    raise KeyError(f"body {body} has no link {link_name!r}")


def load_sapien(asset: Any, scene: Any, position_m: Sequence[float] = (0, 0, 0),
                orientation_xyzw: Sequence[float] = (0, 0, 0, 1), *, fixed_base: bool = False) -> Any:
    """Load ``asset`` into a SAPIEN scene with its asset frame at the given world pose.

    Returns:
        A ``sapien.Entity`` for single-link assets, a ``PhysxArticulation`` for multi-link ones.
    """
    import sapien

    pos, orn = asset_to_base(asset, position_m, orientation_xyzw)
    pose = sapien.Pose(pos, [orn[3], orn[0], orn[1], orn[2]])  # SAPIEN quaternions are wxyz
    loader = scene.create_urdf_loader()
    loader.fix_root_link = fixed_base
    loader.load_multiple_collisions_from_file = True
    arts, actors, _ = loader.parse(str(asset.urdf))
    if arts:
        # A fixed root ignores set_root_pose after building: the pose must be the builder's.
        arts[0].set_initial_pose(pose)
        art = arts[0].build()
        art.set_root_pose(pose)
        return art
    builder = actors[0]
    if fixed_base:
        builder.set_physx_body_type("static")
        # SAPIEN 3.0.3's builder would assign the URDF mass to the static component, which has no
        # mass attribute (AttributeError); static bodies need no inertia.
        builder._auto_inertial = True
    builder.set_initial_pose(pose)
    return builder.build(name=asset.name)
