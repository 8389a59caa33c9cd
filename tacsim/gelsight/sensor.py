"""The GelSight sensor in a World: PyBullet contact on the gel link + SAPIEN depth + optics.

The gel is a link of some body. Its frame (`gel_frame`, relative to the link's URDF frame) sits at
the gel's base, centred, with x to the image's right, y to the image's bottom and z out of the gel
toward the object. An orthographic depth camera there looks out through the gel (whose faces are
back-facing from inside and so invisible) and sees what penetrates it.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from tacsim.camera import CameraConfig
from tacsim.gelsight.config import SensorConfig
from tacsim.gelsight.constants import build_constants
from tacsim.gelsight.mechanics import (compliance_update, contact_patch, load_shear, normal_force_n,
                                      shear_limit_mm, twist_limit_rad)
from tacsim.gelsight.optics_fast import render_frame  # optics_numpy.render_frame, fused (test_optics_fast)
from tacsim.gelsight.optics_numpy import TactileFrame, indentation_from_depth, reference_frame
from tacsim.gelsight.record import TouchRecord, indentation_at_output
from tacsim.transforms import Pose

# Camera axes (x forward, y left, z up) expressed in the gel frame (x right, y down, z out).
_CAMERA_IN_GEL = Pose.from_rotation(np.zeros(3), Rotation.from_matrix(
    np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])))
# Reads to wait, after the gel's contact manifolds were rebuilt on a stiffness change, for PyBullet to
# find as many contact points as before (it adds about one a step as the contact moves).
REBUILD_WAIT_READS = 3
# A rebuild restarts each of the gel's manifolds from the one point Bullet's narrowphase finds, and
# Bullet adds the others only as the contact moves, so a held part that does not move stays on that
# point: PegInHole seed 0's peg, its line contact on two points at the end of the grasp, sat on one
# after the feedback's first rebuild, sank to 1.06 mm at that end (imprint 17 -> 53 N at the same
# 20 N grip) and the feedback chased it for eight reads; seed 1's turned 0.9 deg onto a new support.
# So a change rebuilds only when the stiffnesses the gel's present points may carry would otherwise
# span more than this factor: below it, the points Bullet regenerates (the deepest, every step) and
# new ones take the new k, the others keep one within x2, and the feedback on the summed force
# absorbs the split. The press rig stays at 0.95-0.99 of the model (every change rebuilding:
# 0.96-1.04). A tighter bound rebuilds more held contacts: the factory corpus of
# tests/policy/test_claims_factory.py (two PegInHole episodes, randomized gel) had sigma in contact
# 1.00x / 1.04x / 1.08x that in free space with 1.25 / 1.5 / 2 (its test asks 1.05x), before the
# reset gave every gel pair its filter entry (`_normalize_filter_pairs`).
REBUILD_SPREAD = 2.0
# A contact's first read counts as settled (the feedback may act on it, see _follow_foundation) when
# the other body moves against the gel by less than this (m/s) at every contact point: a grasp that
# settled before the sensor was first read (TacsimEnv.reset's grasp_in_hand runs six control steps
# unread) rather than one still arriving.
SETTLED_SPEED_M_PER_S = 0.005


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
        world.pb.changeDynamics(body.uid, link, lateralFriction=g.friction)
        self.reset_compliance()
        w_mm, h_mm = config.size_mm
        dw = max(1, round(config.width_px * config.depth_render_scale))
        dh = max(1, round(config.height_px * config.depth_render_scale))
        thickness_m = g.thickness_mm / 1000.0
        self.depth_camera = world.add_camera(
            CameraConfig(name=f"{name}/depth", width=dw, height=dh, near=1e-6, far=thickness_m * 1.0005,
                         orthographic=True, ortho_half_width=w_mm / 2000.0, ortho_half_height=h_mm / 2000.0),
            mount=(body, link, gel_frame * _CAMERA_IN_GEL))
        self.renders = 0  # depth captures actually rendered (tests check the no-contact shortcut)
        # What the last read gave the optics and markers (record.render_record remakes its frame).
        self.last_record: TouchRecord | None = None
        # PyBullet's summed normal force on the gel at the last read (N): what the feedback matched.
        self.engine_normal_force_n = 0.0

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
        self.world.pb.changeDynamics(self.body.uid, self.link, lateralFriction=config.gel.friction)
        self.reset_compliance()
        self._anchor = None
        if seed is not None:
            self._rng = np.random.default_rng(seed)

    @property
    def contact_stiffness_n_per_m(self) -> float:
        """The penalty stiffness PyBullet uses on the gel link now (N/m per contact point)."""
        return self._applied[0]

    def reset_compliance(self) -> None:
        """Put PyBullet's gel back to the config's starting stiffness and damping (a new episode, a
        new config), so its physics does not depend on what touched it before.

        It does the same whatever k was: the old rebuild of the gel's manifolds when the feedback
        had moved k made what Bullet kept from a reset depend on the episode before. In the feedback
        mode the gel gets an explicit, enabled collision-filter entry with every other body's links
        (`_normalize_filter_pairs`), which drops its manifolds (TacsimEnv.reset drops every manifold
        right after this anyway, `_flush_contacts`); PyBullet makes them again at the next step."""
        self._restart_contact()
        if self.config.gel.compliance == "foundation":
            self._normalize_filter_pairs()

    def _restart_contact(self) -> None:
        """The config's stiffness and a fresh feedback state (a new episode, or a contact that ended)."""
        k = self.config.gel.contact_stiffness_n_per_m
        self._apply_stiffness(k)
        # A fresh start: nothing from the previous contact (or episode) to wait for.
        self._points = 0  # PyBullet's contact points on the gel at the previous read
        self._rebuild_wait = (0, 0)  # (points before the last manifold rebuild, reads left to wait for them)
        self._carried = (k, k)  # lowest and highest stiffness the gel's present points may carry
        self._updates = 0  # feedback updates since the contact began

    def _normalize_filter_pairs(self) -> None:
        # A manifold rebuild (`_rebuild_manifolds`) leaves PyBullet a collision-filter entry for the
        # pair it toggled, and a pair with an entry is simulated in the last digits otherwise than one
        # without: an episode then depended on which pairs the episodes before it had rebuilt
        # (PegInHole expert, seeds 1000-1009 run in one env against one env each: 7 of 10 differed
        # once rebuilds became rare, 1 of 10 when every change rebuilt). So at each reset every pair
        # of the gel with another body's link gets its entry, enabled (the default: they collide;
        # nothing in tacsim filters the gel). Setting an entry drops that pair's manifold. A body
        # added after a reset gets its entry at the next one, or at its first rebuild.
        pb, me = self.world.pb, self.body.uid
        for i in range(pb.getNumBodies()):
            uid = pb.getBodyUniqueId(i)
            if uid == me:
                continue
            for link in range(-1, pb.getNumJoints(uid)):
                pb.setCollisionFilterPair(me, uid, self.link, link, 1)

    def _apply_stiffness(self, k: float) -> bool:
        """Give PyBullet's gel link stiffness k and its damping; False (and no call) if it has them."""
        g = self.config.gel
        damping = g.contact_damping_n_s_per_m * math.sqrt(k / g.contact_stiffness_n_per_m)
        if (float(k), damping) == getattr(self, "_applied", None):  # (stiffness, damping) PyBullet has
            # Nothing changes: no call, no manifold rebuild either (the penalty default never
            # changes k and must be the old physics exactly).
            return False
        self._applied = (float(k), damping)
        # Damping with sqrt(k) keeps the damping ratio of a part resting on the gel that of the
        # configured pair, whatever the stiffness.
        self.world.pb.changeDynamics(self.body.uid, self.link, contactStiffness=float(k), contactDamping=damping)
        return True

    def _set_stiffness(self, k: float) -> None:
        """The feedback's new stiffness: applied, and the gel's manifolds rebuilt if their points'
        stiffnesses would otherwise spread over more than REBUILD_SPREAD."""
        if not self._apply_stiffness(k):
            return
        lo, hi = min(self._carried[0], k), max(self._carried[1], k)
        if hi <= REBUILD_SPREAD * lo:
            self._carried = (lo, hi)
            return
        self._carried = (k, k)
        self._rebuild_manifolds()

    def _rebuild_manifolds(self) -> None:
        # Bullet copies the stiffness into a contact point when the point is made and keeps it while
        # the point persists; a convex pair adds one point per step, so a held contact's older
        # points would keep the stiffness they were born with (a lying cylinder: three of four
        # points at 26 kN/m with the gel set to 1 kN/m). Dropping the gel's contact manifolds and
        # rebuilding them at once (Bullet regenerates a whole manifold for a new pair) puts every
        # point on the new stiffness; the solver's warm start of those points is lost, and a contact
        # that does not move keeps only the point the narrowphase finds (REBUILD_SPREAD).
        pb = self.world.pb
        contacts = self.contacts()
        pairs = {(c[2], c[4]) for c in contacts}
        self._rebuild_wait = (len(contacts), REBUILD_WAIT_READS)
        if pairs:
            for other, link in pairs:
                pb.setCollisionFilterPair(self.body.uid, other, self.link, link, 0)
            pb.performCollisionDetection()
            for other, link in pairs:
                pb.setCollisionFilterPair(self.body.uid, other, self.link, link, 1)
            pb.performCollisionDetection()

    def _contact_speed(self, contacts: list) -> float:
        """Largest speed (m/s) of the other body relative to the gel at a contact point."""
        pb = self.world.pb

        def motion(uid: int, link: int):  # centre of mass, its velocity, angular velocity
            if link == -1:
                return pb.getBasePositionAndOrientation(uid)[0], *pb.getBaseVelocity(uid)
            s = pb.getLinkState(uid, link, computeLinkVelocity=1, computeForwardKinematics=1)
            return s[0], s[6], s[7]

        def velocity_at(m, p):
            c, v, w = (np.asarray(x, np.float64) for x in m)
            return v + np.cross(w, p - c)

        gel = motion(self.body.uid, self.link)
        speed = 0.0
        for c in contacts:
            p = np.asarray(c[6], np.float64)
            rel = velocity_at(motion(c[2], c[4]), p) - velocity_at(gel, p)
            speed = max(speed, float(np.linalg.norm(rel)))
        return speed

    def _follow_foundation(self, model_n: float, engine_n: float, contacts: list) -> None:
        """Move PyBullet's gel stiffness toward the value at which its summed normal force equals the
        foundation's (mechanics.compliance_update); nothing in "penalty" mode.

        Only while PyBullet's contact is settled: as many points as at the previous read (or, at a
        contact's first read, the other body still against the gel: SETTLED_SPEED_M_PER_S), and,
        after a rebuild (`_rebuild_manifolds`), as many as before it (for at most
        REBUILD_WAIT_READS reads). A manifold still gaining points carries the load on too few of
        them; matching that frame's force is undone when the rest arrive (a lying cylinder pressed
        2 mm cycled between 1 and 2 points, 49 and 111 N, while the model said 73 N)."""
        g = self.config.gel
        if g.compliance != "foundation":
            self._points = len(contacts)
            return
        points, first = len(contacts), self._points == 0
        settled = points == self._points or (first and self._contact_speed(contacts) < SETTLED_SPEED_M_PER_S)
        self._points = points
        want, left = self._rebuild_wait
        if points < want and left > 0:
            self._rebuild_wait = (want, left - 1)
            return
        self._rebuild_wait = (0, 0)
        if not settled:
            return
        k = compliance_update(self.contact_stiffness_n_per_m, model_n, engine_n, g.compliance_range_n_per_m,
                              first=self._updates == 0)
        if k != self.contact_stiffness_n_per_m:
            self._updates += 1
            self._set_stiffness(k)

    def gel_pose(self) -> Pose:
        return self.world.link_pose(self.body, self.link) * self.gel_frame

    def contacts(self) -> list:
        return self.world.pb.getContactPoints(bodyA=self.body.uid, linkIndexA=self.link)

    def capture_indentation(self, contacts: list | None = None) -> np.ndarray:
        """Render the depth camera and return the indentation map (H, W) in mm at output size.

        With ``contacts`` (PyBullet contact points on the gel) only the links they name are drawn:
        nothing else can be inside the gel, and skipping the arm makes the picture ~4x cheaper."""
        return indentation_at_output(self.capture_render_indentation(contacts), self.config.width_px,
                                     self.config.height_px)

    def capture_render_indentation(self, contacts: list | None = None) -> np.ndarray:
        """capture_indentation at the depth render's own size (what a TouchRecord stores)."""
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
        return indentation_from_depth(depth_mm, self.config.gel.thickness_mm)

    def read(self) -> TactileFrame:
        """One frame. Without PyBullet contact on the gel link the render is skipped and the
        reference frame returned.

        Normal force: the elastic foundation over the rendered indentation (`mechanics`). Shear and
        twist: the gel's surface displacement, which is the tangential load it carries (PyBullet's
        friction forces on the gel link, and their torque about the normal) over the shear
        stiffness, plus the contact's own displacement relative to the gel since it began (a press
        dragged sideways), together stopped at the friction limit, beyond which the contact slips.

        What the optics and markers were given is kept in `last_record` (a TouchRecord, from which
        record.render_record remakes the frame).
        """
        noise_index = int(self._rng.integers(len(self.const.noise_bank)))
        contacts = self.contacts()
        self.engine_normal_force_n = float(sum(c[9] for c in contacts))
        if not contacts:
            # A contact that ended: the next one starts from the config's stiffness, not from what
            # suited the last object (and, with no points left, none carries an older one).
            self._anchor = None
            self._restart_contact()
            self.last_record = TouchRecord(rendered=False, indentation_mm=None, noise_index=noise_index)
            return reference_frame(self.const, noise_index)
        ind_render = self.capture_render_indentation(contacts)
        ind = indentation_at_output(ind_render, self.config.width_px, self.config.height_px)
        if not ind.any():  # touching PyBullet-wise but not penetrating visibly (sub-pixel contact)
            self.last_record = TouchRecord(rendered=True, indentation_mm=ind_render, noise_index=noise_index)
            return reference_frame(self.const, noise_index)
        g = self.config.gel
        patch = contact_patch(ind, self.config.mm_per_px)
        normal = normal_force_n(patch, g.foundation_modulus_mpa, g.thickness_mm)
        gel = self.gel_pose()
        to_gel = gel.inv()
        # The contact's centre on the undeformed gel surface, gel frame (m).
        cx, cy = patch.centroid_px
        centre_gel = np.array([(cx - (self.config.width_px - 1) / 2.0) * self.config.mm_per_px,
                               (cy - (self.config.height_px - 1) / 2.0) * self.config.mm_per_px,
                               g.thickness_mm]) / 1000.0
        force_t, torque = transmitted_load(contacts, to_gel, centre_gel)
        # The object pressing hardest carries the kinematic part of shear and twist.
        by_link: dict[tuple[int, int], float] = {}
        for c in contacts:
            by_link[(c[2], c[4])] = by_link.get((c[2], c[4]), 0.0) + c[9]
        other, other_link = max(by_link, key=by_link.get)
        # PyBullet's friction coefficient for the pair is the product of the two bodies' (Bullet's
        # combined friction); the gel slips where the engine lets the object slide.
        mu = g.friction * self.world.pb.getDynamicsInfo(other, other_link)[1]
        # The friction limit is the engine's: PyBullet decides whether the contact sticks, from its
        # own normal load, and the gel must not show slip while the part is held. (With compliance
        # "foundation" that load is the foundation force within the feedback's dead band once it
        # has settled; docs/sensor.md, "Gel mechanics".)
        load_n = self.engine_normal_force_n
        # PyBullet's compliance follows the model: this frame's two forces set the next frames' stiffness.
        self._follow_foundation(normal, load_n, contacts)
        shear_mm, twist = self._shear_and_twist(other, to_gel, centre_gel, load_n, force_t, torque, patch, mu)
        # The tangential force the gel carries is its shear times its stiffness (equal to PyBullet's
        # friction load while that sticks and nothing else moved the contact).
        k = g.shear_stiffness_n_per_mm
        self.last_record = TouchRecord(rendered=True, indentation_mm=ind_render, noise_index=noise_index,
                                       shear_mm=shear_mm, twist_rad=twist, normal_force_n=normal,
                                       shear_force_n=(k * shear_mm[0], k * shear_mm[1]),
                                       centre_px=(float(cx), float(cy)))
        return render_frame(ind, self.const, shear_mm=shear_mm, twist_rad=twist, noise_index=noise_index,
                            normal_force_n=normal, shear_force_n=self.last_record.shear_force_n)

    def _shear_and_twist(self, other: int, to_gel: Pose, centre_gel: np.ndarray, normal_n: float,
                         force_t_n: np.ndarray, torque_n_mm: float, patch, friction: float):
        """Shear (mm) and twist (rad) of the gel surface: load / stiffness (PyBullet holds a gripped
        part rigidly, so the load is what shears the gel) plus the object's displacement relative
        to the gel since the contact began (a press moved sideways, which PyBullet resolves as
        sliding on a shear-rigid surface), limited by friction: beyond mu * N the object slips and
        the anchor slides with it."""
        k = self.config.gel.shear_stiffness_n_per_mm
        load_shear_mm, load_twist = load_shear(force_t_n, torque_n_mm, normal_n, patch, friction, k)
        p, q = self.world.pb.getBasePositionAndOrientation(other)
        rel = to_gel * Pose.from_xyzw(p, q)
        if self._anchor is None or self._anchor_body != other:
            self._anchor, self._anchor_body = rel, other
        c_obj = rel.inv().apply(centre_gel)
        then = self._anchor.apply(c_obj)
        moved = (centre_gel - then)[:2] * 1000.0
        shear = moved + load_shear_mm
        limit_mm = shear_limit_mm(normal_n, friction, k)
        mag = float(np.hypot(*shear))
        if mag > limit_mm:
            # |excess| <= |moved| because the load part is already within the limit: the anchor
            # only ever slides back over the way the object went.
            excess = shear * (1.0 - limit_mm / mag)
            self._anchor = Pose(self._anchor.p + np.array([excess[0], excess[1], 0.0]) / 1000.0, self._anchor.q)
            shear = shear - excess
        turned = float((rel.rotation * self._anchor.rotation.inv()).as_rotvec()[2])
        twist = turned + load_twist
        tw_limit = twist_limit_rad(normal_n, friction, patch, k)
        if abs(twist) > tw_limit:
            excess = twist - math.copysign(tw_limit, twist)
            rz = Pose.from_rotation(np.zeros(3), Rotation.from_rotvec([0.0, 0.0, excess]))
            about = Pose(centre_gel) * rz * Pose(-centre_gel)
            self._anchor = about * self._anchor
            twist -= excess
        return (float(shear[0]), float(shear[1])), float(twist)


def transmitted_load(contacts: list, to_gel: Pose, centre_gel: np.ndarray) -> tuple[np.ndarray, float]:
    """Tangential force (N, gel x and y) and torque about the gel normal through ``centre_gel``
    (N mm) that the touching objects exert on the gel through friction.

    PyBullet's lateral friction forces (``getContactPoints`` fields 10-13) act on body A, the gel,
    along the reported directions. The normal forces are left out: their in-plane part is the tilt
    of the engine's contact normals, not load carried by shear."""
    if not contacts:
        return np.zeros(2), 0.0
    f_world = np.array([c[10] * np.asarray(c[11]) + c[12] * np.asarray(c[13]) for c in contacts])
    p_world = np.array([0.5 * (np.asarray(c[5]) + np.asarray(c[6])) for c in contacts])
    f_gel = to_gel.rotation.apply(f_world)
    r_gel = to_gel.apply(p_world) - centre_gel
    torque_nm = float(np.sum(r_gel[:, 0] * f_gel[:, 1] - r_gel[:, 1] * f_gel[:, 0]))
    return f_gel[:, :2].sum(axis=0), torque_nm * 1000.0
