"""The GelSight sensor in a World: PyBullet contact on the gel link + SAPIEN depth + optics.

The gel is a link of some body. Its frame (`gel_frame`, relative to the link's URDF frame) sits at
the gel's base, centred, with x to the image's right, y to the image's bottom and z out of the gel
toward the object. An orthographic depth camera there looks out through the gel (whose faces are
back-facing from inside and so invisible) and sees what penetrates it.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from tacsim.camera import CameraConfig
from tacsim.gelsight.config import SensorConfig
from tacsim.gelsight.constants import build_constants
from tacsim.gelsight.optics_numpy import TactileFrame, indentation_from_depth, reference_frame, render_frame
from tacsim.transforms import Pose

# Camera axes (x forward, y left, z up) expressed in the gel frame (x right, y down, z out).
_CAMERA_IN_GEL = Pose.from_rotation(np.zeros(3), Rotation.from_matrix(
    np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])))


class GelSightSensor:
    """A GelSight-type sensor on one link of a World body.

    Args:
        world: the World (rendering on).
        body, link: the PyBullet body and link index that is the gel.
        gel_frame: pose of the gel frame in the link's URDF frame.
        config: the sensor description.
        seed: seeds the per-frame noise choice.
    """

    def __init__(self, world, body, link: int, gel_frame: Pose, config: SensorConfig, seed: int = 0,
                 name: str = "gelsight"):
        self.world, self.body, self.link, self.config, self.name = world, body, link, config, name
        self.gel_frame = gel_frame
        self.const = build_constants(config)
        self._rng = np.random.default_rng(seed)
        self._anchor: Pose | None = None
        self._anchor_body: int | None = None
        g = config.gel
        # The gel's compliance lives in the contact: a penalty stiffness lets objects sink in.
        world.pb.changeDynamics(body.uid, link, contactStiffness=g.contact_stiffness_n_per_m,
                                contactDamping=g.contact_damping_n_s_per_m, lateralFriction=g.friction)
        w_mm, h_mm = config.size_mm
        dw = max(1, round(config.width_px * config.depth_render_scale))
        dh = max(1, round(config.height_px * config.depth_render_scale))
        thickness_m = g.thickness_mm / 1000.0
        self.depth_camera = world.add_camera(
            CameraConfig(name=f"{name}/depth", width=dw, height=dh, near=1e-6, far=thickness_m * 1.0005,
                         orthographic=True, ortho_half_width=w_mm / 2000.0, ortho_half_height=h_mm / 2000.0),
            mount=(body, link, gel_frame * _CAMERA_IN_GEL))
        self.renders = 0  # depth captures actually rendered (tests check the no-contact shortcut)

    def set_config(self, config: SensorConfig, seed: int | None = None) -> None:
        """Swap the sensor description (domain randomization between episodes). The field of view
        and depth resolution must stay those the depth camera was built with."""
        old = self.config
        if (config.width_px, config.height_px, config.mm_per_px, config.depth_render_scale,
                config.gel.thickness_mm) != (old.width_px, old.height_px, old.mm_per_px,
                                             old.depth_render_scale, old.gel.thickness_mm):
            raise ValueError("set_config cannot change resolution, mm_per_px, depth_render_scale or gel "
                             "thickness (the depth camera is built for them); make a new sensor instead")
        self.config = config
        self.const = build_constants(config)
        g = config.gel
        self.world.pb.changeDynamics(self.body.uid, self.link, contactStiffness=g.contact_stiffness_n_per_m,
                                     contactDamping=g.contact_damping_n_s_per_m, lateralFriction=g.friction)
        self._anchor = None
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    def gel_pose(self) -> Pose:
        return self.world.link_pose(self.body, self.link) * self.gel_frame

    def contacts(self) -> list:
        return self.world.pb.getContactPoints(bodyA=self.body.uid, linkIndexA=self.link)

    def capture_indentation(self, contacts: list | None = None) -> np.ndarray:
        """Render the depth camera and return the indentation map (H, W) in mm at output size.

        With ``contacts`` (PyBullet contact points on the gel) only the links they name are drawn:
        nothing else can be inside the gel, and skipping the arm makes the picture ~4x cheaper."""
        links = None if contacts is None else {(c[2], c[4]) for c in contacts}
        self.world.update_render()
        if links is None:
            self.depth_camera.take_picture()
            depth_mm = self.depth_camera.depth() * 1000.0
        else:
            with self.world.render_only(links):
                self.depth_camera.take_picture()
                depth_mm = self.depth_camera.depth() * 1000.0
        self.renders += 1
        ind = indentation_from_depth(depth_mm, self.config.gel.thickness_mm)
        if ind.shape != (self.config.height_px, self.config.width_px):
            ind = cv2.resize(ind, (self.config.width_px, self.config.height_px), interpolation=cv2.INTER_LINEAR)
        return ind

    def read(self) -> TactileFrame:
        """One frame. Without PyBullet contact on the gel link the render is skipped and the
        reference frame returned."""
        noise_index = int(self._rng.integers(len(self.const.noise_bank)))
        contacts = self.contacts()
        if not contacts:
            self._anchor = None
            return reference_frame(self.const, noise_index)
        gel = self.gel_pose()
        to_gel = gel.inv()
        normal = sum(c[9] for c in contacts)
        friction_world = sum(c[10] * np.asarray(c[11]) + c[12] * np.asarray(c[13]) for c in contacts)
        friction_gel = gel.rotation.inv().apply(friction_world)
        # The object pressing hardest defines shear and twist.
        by_body: dict[int, float] = {}
        for c in contacts:
            by_body[c[2]] = by_body.get(c[2], 0.0) + c[9]
        other = max(by_body, key=by_body.get)
        pts = np.array([c[6] for c in contacts if c[2] == other])
        centre_gel = to_gel.apply(pts.mean(axis=0))
        shear_mm, twist = self._shear_and_twist(other, to_gel, centre_gel, normal, contacts)
        ind = self.capture_indentation(contacts)
        if not ind.any():  # touching PyBullet-wise but not penetrating visibly (sub-pixel contact)
            return reference_frame(self.const, noise_index)
        return render_frame(ind, self.const, shear_mm=shear_mm, twist_rad=twist, noise_index=noise_index,
                            normal_force_n=normal, shear_force_n=(float(friction_gel[0]), float(friction_gel[1])))

    def _shear_and_twist(self, other: int, to_gel: Pose, centre_gel: np.ndarray, normal_n: float, contacts: list):
        """Tangential displacement (mm) and twist (rad) of the object relative to the gel since the
        contact began, limited by friction: beyond friction * normal force the object slips and the
        anchor slides with it."""
        p, q = self.world.pb.getBasePositionAndOrientation(other)
        rel = to_gel * Pose.from_xyzw(p, q)
        if self._anchor is None or self._anchor_body != other:
            self._anchor, self._anchor_body = rel, other
            return (0.0, 0.0), 0.0
        c_obj = rel.inv().apply(centre_gel)
        then = self._anchor.apply(c_obj)
        shear = (centre_gel - then)[:2] * 1000.0
        twist = float((rel.rotation * self._anchor.rotation.inv()).as_rotvec()[2])
        g = self.config.gel
        limit_mm = g.friction * normal_n / g.shear_stiffness_n_per_mm
        mag = float(np.hypot(*shear))
        if mag > limit_mm:
            excess = shear * (1.0 - limit_mm / mag)
            self._anchor = Pose(self._anchor.p + np.array([excess[0], excess[1], 0.0]) / 1000.0, self._anchor.q)
            shear = shear - excess
        # Torsional slip: the twist that moves the contact's rim by the shear limit.
        twist_limit = limit_mm / max(_contact_radius_mm(contacts), 1.0)
        if abs(twist) > twist_limit:
            excess = twist - math.copysign(twist_limit, twist)
            rz = Pose.from_rotation(np.zeros(3), Rotation.from_rotvec([0.0, 0.0, excess]))
            about = Pose(centre_gel) * rz * Pose(-centre_gel)
            self._anchor = about * self._anchor
            twist -= excess
        return (float(shear[0]), float(shear[1])), twist


def _contact_radius_mm(contacts: list) -> float:
    """Largest distance of a contact point from their centroid (mm); 1 mm for a single point."""
    pts = np.array([c[6] for c in contacts])
    if len(pts) < 2:
        return 1.0
    return float(np.linalg.norm(pts - pts.mean(axis=0), axis=1).max() * 1000.0)
