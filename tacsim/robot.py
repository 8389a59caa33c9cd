"""Franka Panda with a coupled parallel gripper, a GelSight fingertip and a compliant Cartesian
controller.

The arm is PyBullet's own ``franka_panda/panda.urdf``, copied verbatim with three additions: the
GelSight fingertip's two links (``gelsight_housing``, ``gelsight_gel``, from an ``assets`` build of
``gelsight_fingertip``) fixed to the left finger's pad, a massless ``tcp`` link midway between the gel
surface and the right finger pad, and absolute mesh paths. SAPIEN mirrors the same visual shapes
through the World, so both engines see one robot.

Divergences from the URDF, documented where PyBullet needs them:

* PyBullet ignores ``<mimic>``: the fingers are coupled by a ``JOINT_GEAR`` constraint (ratio -1)
  and driven by one force-limited position motor each (equal targets), so they close symmetrically
  about the tcp.
* The arm is torque controlled: the default velocity motors are switched off and every physics
  substep applies a Cartesian impedance law (``tau = J^T (K e - D v) + g + c + nullspace``). The
  target moves by the action once per control step and is kept within ``max_pos_error_m`` /
  ``max_rot_error_rad`` of the measured pose, so a blocked arm presses with a bounded force
  (about ``pos_stiffness * max_pos_error``) instead of winding up.

Frames: the tcp has the hand's axes (z along the fingers, y the closing axis pointing at the left
(sensor) finger). With the hand pointing down, x is the jaw's long side.
"""

from __future__ import annotations

import hashlib
import math
import os
import warnings
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pybullet as pb
import pybullet_data
from scipy.spatial.transform import Rotation

from tacsim.transforms import Pose

PANDA_URDF = Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"
ARM_JOINTS = 7
FINGER_MAX_Q_M = 0.04         # panda_finger_joint limit (each finger)
FINGER_PAD_Z_M = 0.040        # gel centre along the left finger (finger frame z; the finger is 54 mm long)
FINGER_ORIGIN_Z_M = 0.0584    # finger joints' origin in the hand frame
HOME_Q = (0.0, -0.3, 0.0, -2.2, 0.0, 1.9, math.pi / 4)
_ORIGIN = [0.0, 0.0, 0.0]
_EYE_ARM = np.eye(ARM_JOINTS)
_EPS_6 = 1e-6 * np.eye(6)


@dataclass(frozen=True)
class ControllerConfig:
    """Cartesian impedance gains and action scaling (SI units).

    Attributes:
        pos_stiffness_n_per_m, rot_stiffness_nm_per_rad: spring between target and tcp.
        pos_damping_n_s_per_m, rot_damping_nm_s_per_rad: damper on the tcp twist.
        max_pos_error_m, max_rot_error_rad: the target never leads the tcp by more (force bound).
        nullspace_stiffness, nullspace_damping: joint-space pull toward the rest posture.
        joint_damping_nm_s_per_rad: extra joint damping (keeps the wrist calm in contact).
        max_delta_pos_m, max_delta_rot_rad: what an action of 1 moves the target per control step.
        grip_force_n: force limit of each finger motor.
        finger_speed_m_per_s: finger motor speed limit.
    """

    pos_stiffness_n_per_m: float = 1500.0
    rot_stiffness_nm_per_rad: float = 40.0
    pos_damping_n_s_per_m: float = 150.0
    rot_damping_nm_s_per_rad: float = 6.0
    max_pos_error_m: float = 0.02
    max_rot_error_rad: float = 0.4
    nullspace_stiffness: float = 4.0
    nullspace_damping: float = 0.8
    joint_damping_nm_s_per_rad: float = 0.5
    max_delta_pos_m: float = 0.02
    max_delta_rot_rad: float = 0.15
    grip_force_n: float = 20.0
    finger_speed_m_per_s: float = 0.1

    def __post_init__(self) -> None:
        for k, v in asdict(self).items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"ControllerConfig.{k} must be a finite number >= 0, got {v!r}")


def _tf(xyz, rpy_or_rot) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = rpy_or_rot if isinstance(rpy_or_rot, np.ndarray) else Rotation.from_euler("xyz", rpy_or_rot).as_matrix()
    m[:3, 3] = xyz
    return m


def _origin(m: np.ndarray) -> dict:
    with warnings.catch_warnings():  # gimbal lock is harmless here: the angles still give m
        warnings.simplefilter("ignore", UserWarning)
        rpy = Rotation.from_matrix(m[:3, :3]).as_euler("xyz")
    return {"xyz": " ".join(f"{v:.9g}" for v in m[:3, 3]), "rpy": " ".join(f"{v:.9g}" for v in rpy)}


# The Panda's visual meshes carry ~100k triangles, which cost ~14 ms per camera picture on lavapipe
# (more than physics). SAPIEN draws them flat white anyway (the mirror's material replaces their
# texture), so a decimated copy looks the same at the camera sizes used here (<= 224 px): at 3000
# faces a link's surface moves by <= 2.5 mm (99th percentile; link6, the worst), under a pixel of
# the fixed cameras. The hand and fingers stay whole: the wrist camera sees them from centimetres.
VISUAL_FACES_PER_LINK = 3000
KEEP_FULL_DETAIL = ("hand.obj", "finger.obj")


def _decimated_visual(src: Path, out_dir: Path) -> Path:
    """A copy of a visual mesh with at most VISUAL_FACES_PER_LINK triangles (quadric decimation)."""
    import trimesh
    if src.name in KEEP_FULL_DETAIL:
        return src
    dst = out_dir / src.name
    if dst.is_file():
        return dst
    loaded = trimesh.load(str(src), force="mesh")
    # Geometry only, vertices merged by position: texture seams would otherwise split the surface
    # into patches whose borders the decimation erodes into cracks.
    mesh = trimesh.Trimesh(loaded.vertices, loaded.faces, process=True)
    if len(mesh.faces) > VISUAL_FACES_PER_LINK:
        mesh = mesh.simplify_quadric_decimation(face_count=VISUAL_FACES_PER_LINK)
        trimesh.repair.fix_normals(mesh)
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(f".{dst.stem}.{os.getpid()}.tmp.obj")
    mesh.export(str(tmp), include_normals=True)
    os.replace(tmp, dst)
    return dst


def compose_urdf(fingertip, out_dir: str | Path) -> Path:
    """Write the Panda + GelSight fingertip URDF (idempotent, keyed by the fingertip's cache key).

    Args:
        fingertip: a ``BuiltAsset`` of ``gelsight_fingertip`` (links ``housing`` and ``gel``).
        out_dir: a writable folder (a cache).

    Returns:
        Path of the composed URDF.
    """
    key = hashlib.sha256(f"{fingertip.key}|{FINGER_PAD_Z_M}|{VISUAL_FACES_PER_LINK}|v2".encode()).hexdigest()[:16]
    out = Path(out_dir) / f"panda_gelsight_{key}.urdf"
    if out.is_file() and all(Path(m.get("filename")).is_file() for m in ET.parse(out).getroot().iter("mesh")):
        return out
    mesh_dir = PANDA_URDF.parent
    tree = ET.parse(PANDA_URDF)
    root = tree.getroot()
    for mesh in root.iter("mesh"):
        fn = mesh.get("filename")
        if fn.startswith("package://"):
            mesh.set("filename", str(mesh_dir / fn[len("package://"):]))
    for visual in root.iter("visual"):
        for mesh in visual.iter("mesh"):
            mesh.set("filename", str(_decimated_visual(Path(mesh.get("filename")), Path(out_dir) / f"panda_visual_{key}")))
    ft = ET.parse(fingertip.urdf).getroot()
    # Mount frame on the left finger: back face on the finger's inner face (finger y = 0), +z (toward
    # the gel) along finger -y (its closing direction), +x along the finger toward its tip.
    r_mount = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    finger_T_mount = _tf([0.0, 0.0, FINGER_PAD_Z_M], r_mount)
    names = {}
    for link in ft.findall("link"):
        new = f"gelsight_{link.get('name')}"
        names[link.get("name")] = new
        link.set("name", new)
        for mesh in link.iter("mesh"):
            mesh.set("filename", str((Path(fingertip.urdf).parent / mesh.get("filename")).resolve()))
        root.append(link)
    for joint in ft.findall("joint"):
        joint.set("name", f"gelsight_{joint.get('name')}")
        for tag in ("parent", "child"):
            el = joint.find(tag)
            el.set("link", names[el.get("link")])
        root.append(joint)
    lp, lq = fingertip.link_in_asset("housing")
    mount_T_housing = _tf(lp, Rotation.from_quat(lq).as_matrix())
    j = ET.SubElement(root, "joint", name="gelsight_mount", type="fixed")
    ET.SubElement(j, "parent", link="panda_leftfinger")
    ET.SubElement(j, "child", link="gelsight_housing")
    ET.SubElement(j, "origin", **_origin(finger_T_mount @ mount_T_housing))
    gel_depth = float(fingertip.facts["gel_surface_pose_in_mount"]["position_mm"][2]) / 1000.0
    tcp = ET.SubElement(root, "link", name="tcp")
    inertial = ET.SubElement(tcp, "inertial")
    ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(inertial, "mass", value="0")
    ET.SubElement(inertial, "inertia", ixx="0", ixy="0", ixz="0", iyy="0", iyz="0", izz="0")
    j = ET.SubElement(root, "joint", name="tcp_joint", type="fixed")
    ET.SubElement(j, "parent", link="panda_hand")
    ET.SubElement(j, "child", link="tcp")
    # Midway between the gel surface (left, at q - gel_depth) and the right pad (at -q): constant
    # for symmetric fingers.
    ET.SubElement(j, "origin", xyz=f"0 {-gel_depth / 2:.9g} {FINGER_ORIGIN_Z_M + FINGER_PAD_Z_M:.9g}", rpy="0 0 0")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tree.write(tmp)
    tmp.replace(out)
    return out


class PandaGelSight:
    """The robot in a World: load once, reset per episode, one `substep()` before each physics step.

    Args:
        world: a tacsim World.
        fingertip: ``BuiltAsset`` of ``gelsight_fingertip``.
        cache_dir: where the composed URDF is written.
        config: controller gains.
        sensor_config: GelSight description; None: no sensor. A sensor needs a rendering World.
        base_pose: world pose of the arm base.
    """

    def __init__(self, world, fingertip, cache_dir: str | Path, config: ControllerConfig | None = None,
                 sensor_config=None, base_pose: Pose = Pose(), seed: int = 0):
        self.world, self.config = world, config or ControllerConfig()
        urdf = compose_urdf(fingertip, cache_dir)
        self.body = world.load_urdf(urdf, "robot", pose=base_pose, fixed_base=True)
        c = world.pb
        self.uid = self.body.uid
        self.link = {c.getJointInfo(self.uid, j)[12].decode(): j for j in range(c.getNumJoints(self.uid))}
        self.movable = [j for j in range(c.getNumJoints(self.uid)) if c.getJointInfo(self.uid, j)[2] != pb.JOINT_FIXED]
        self.arm = self.movable[:ARM_JOINTS]
        self.fingers = self.movable[ARM_JOINTS:]
        self.tcp_link = self.link["tcp"]
        self.hand_link = self.link["panda_hand"]
        self.gel_link = self.link["gelsight_gel"]
        self.gel_depth_m = float(fingertip.facts["gel_surface_pose_in_mount"]["position_mm"][2]) / 1000.0
        self.max_width_m = 2 * FINGER_MAX_Q_M - self.gel_depth_m
        for j in self.movable:
            c.changeDynamics(self.uid, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0)
        for j in self.fingers:
            c.changeDynamics(self.uid, j, lateralFriction=1.0, spinningFriction=0.01)
        # PyBullet ignores <mimic>: couple the fingers (q_left = q_right).
        self._gear = c.createConstraint(self.uid, self.fingers[0], self.uid, self.fingers[1], pb.JOINT_GEAR,
                                        [1, 0, 0], [0, 0, 0], [0, 0, 0])
        c.changeConstraint(self._gear, gearRatio=-1, erp=0.1, maxForce=200)
        # Torque control: switch the default velocity motors off.
        c.setJointMotorControlArray(self.uid, self.arm, pb.VELOCITY_CONTROL, forces=[0.0] * len(self.arm))
        self.rest_q = np.array(HOME_Q)
        self.target = Pose()
        self.gripper_cmd = 1.0
        self.sensor = None
        if sensor_config is not None:
            from tacsim.gelsight.sensor import GelSightSensor
            lp, lq = fingertip.link_in_asset("gel")
            # Gel frame (sensor convention): at the gel's base, axes of the mount frame; the gel link
            # frame sits at the pad's centre of mass (half the thickness above its base).
            mount_gel_base = np.array([0.0, 0.0, float(fingertip.facts["gel_back_z_mm"]) / 1000.0])
            gel_frame = Pose.from_xyzw(lp, lq).inv() * Pose(mount_gel_base)
            self.sensor = GelSightSensor(world, self.body, self.gel_link, gel_frame, sensor_config, seed=seed)
        self.reset()

    # -- state ---------------------------------------------------------------------------------
    def tcp_pose(self) -> Pose:
        return self.world.link_pose(self.body, self.tcp_link)

    def tcp_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        s = self.world.pb.getLinkState(self.uid, self.tcp_link, computeLinkVelocity=1, computeForwardKinematics=1)
        return np.asarray(s[6]), np.asarray(s[7])

    def finger_q(self) -> np.ndarray:
        return np.array([self.world.pb.getJointState(self.uid, j)[0] for j in self.fingers])

    def gripper_width(self) -> float:
        """Distance between the gel surface and the right finger pad (m)."""
        return max(0.0, float(self.finger_q().sum() - self.gel_depth_m))

    def state(self) -> np.ndarray:
        """7-d: tcp xyz (m), tcp rotation vector (rad), gripper opening (m)."""
        p = self.tcp_pose()
        return np.concatenate([p.p, p.rotation.as_rotvec(), [self.gripper_width()]]).astype(np.float32)

    def joint_q(self) -> np.ndarray:
        return np.array([self.world.pb.getJointState(self.uid, j)[0] for j in self.arm])

    # -- episode -------------------------------------------------------------------------------
    def reset(self, tcp_pose: Pose | None = None, gripper_width_m: float | None = None,
              q: np.ndarray | None = None) -> None:
        """Place the arm (at joint angles q, or by IK at a tcp pose) at rest, fingers at a width."""
        c = self.world.pb
        q = np.array(HOME_Q if q is None else q, np.float64)
        for j, v in zip(self.arm, q):
            c.resetJointState(self.uid, j, v, 0.0)
        if tcp_pose is not None:
            for _ in range(3):  # IK from the rest posture, refined from its own answer
                sol = c.calculateInverseKinematics(
                    self.uid, self.tcp_link, tcp_pose.p.tolist(), tcp_pose.q_xyzw.tolist(),
                    lowerLimits=[-2.9, -1.76, -2.9, -3.07, -2.9, -0.01, -2.9],
                    upperLimits=[2.9, 1.76, 2.9, -0.07, 2.9, 3.75, 2.9],
                    jointRanges=[5.8, 3.5, 5.8, 3.0, 5.8, 3.8, 5.8], restPoses=list(self.rest_q),
                    maxNumIterations=200, residualThreshold=1e-6)
                for j, v in zip(self.arm, sol[:ARM_JOINTS]):
                    c.resetJointState(self.uid, j, v, 0.0)
        width = self.max_width_m if gripper_width_m is None else gripper_width_m
        fq = float(np.clip((width + self.gel_depth_m) / 2, 0.0, FINGER_MAX_Q_M))
        for j in self.fingers:
            c.resetJointState(self.uid, j, fq, 0.0)
        self.target = self.tcp_pose()
        self.rest_q = self.joint_q()
        self.set_gripper(1.0 if gripper_width_m is None else self._width_to_cmd(width))

    def _width_to_cmd(self, width: float) -> float:
        return float(np.clip(2 * width / self.max_width_m - 1, -1, 1))

    # -- commands ------------------------------------------------------------------------------
    def set_gripper(self, cmd: float) -> None:
        """cmd in [-1, 1]: -1 closed, 1 fully open, linear in opening width in between."""
        self.gripper_cmd = float(np.clip(cmd, -1.0, 1.0))
        width = (self.gripper_cmd + 1) / 2 * self.max_width_m
        fq = float(np.clip((width + self.gel_depth_m) / 2, 0.0, FINGER_MAX_Q_M))
        if self.gripper_cmd <= -1.0 + 1e-6:
            fq = self.gel_depth_m / 2  # width 0: the gel meets the right pad
        c = self.config
        # maxVelocity per motor: changeDynamics(maxJointVelocity) would clamp the whole body.
        for j in self.fingers:
            self.world.pb.setJointMotorControl2(self.uid, j, pb.POSITION_CONTROL, targetPosition=fq,
                                                force=c.grip_force_n, positionGain=0.05,
                                                maxVelocity=c.finger_speed_m_per_s)

    def apply_action(self, action) -> None:
        """7-d action in [-1, 1]: delta position (x max_delta_pos_m, world frame), delta rotation
        vector (x max_delta_rot_rad, world frame), gripper command."""
        a = np.clip(np.nan_to_num(np.asarray(action, np.float64), nan=0.0), -1.0, 1.0)
        c = self.config
        dp = a[:3] * c.max_delta_pos_m
        dr = Rotation.from_rotvec(a[3:6] * c.max_delta_rot_rad)
        self.set_target(Pose.from_rotation(self.target.p + dp, dr * self.target.rotation))
        self.set_gripper(a[6])

    def set_target(self, pose: Pose) -> None:
        """Set the impedance target, clamped to stay within the error bounds of the tcp."""
        c = self.config
        cur = self.tcp_pose()
        e = pose.p - cur.p
        n = np.linalg.norm(e)
        p = cur.p + e * (c.max_pos_error_m / n) if n > c.max_pos_error_m else pose.p
        er = (pose.rotation * cur.rotation.inv()).as_rotvec()
        m = np.linalg.norm(er)
        rot = pose.rotation if m <= c.max_rot_error_rad else \
            Rotation.from_rotvec(er * (c.max_rot_error_rad / m)) * cur.rotation
        self.target = Pose.from_rotation(p, rot)

    def substep(self) -> None:
        """Apply the impedance torques for one physics step (call before each stepSimulation)."""
        # Runs 24 times a control step (~70 us each, about 30 us of it in PyBullet's calls): each
        # PyBullet result is converted once and the constant matrices are module-level.
        c, cfg = self.world.pb, self.config
        states = c.getJointStates(self.uid, self.movable)
        q = [s[0] for s in states]
        qd = [s[1] for s in states]
        s = c.getLinkState(self.uid, self.tcp_link, computeLinkVelocity=1, computeForwardKinematics=1)
        pos, v, w = np.array(s[4]), np.array(s[6]), np.array(s[7])
        zeros = [0.0] * len(q)
        jl, ja = c.calculateJacobian(self.uid, self.tcp_link, _ORIGIN, q, qd, zeros)
        jac = np.array(jl + ja)[:, :ARM_JOINTS]
        e_p = self._target_p - pos
        e_r = _rotvec_between(self._target_xyzw, s[5])
        f = np.empty(6)
        f[:3] = cfg.pos_stiffness_n_per_m * e_p - cfg.pos_damping_n_s_per_m * v
        f[3:] = cfg.rot_stiffness_nm_per_rad * e_r - cfg.rot_damping_nm_s_per_rad * w
        bias = np.array(c.calculateInverseDynamics(self.uid, q, qd, zeros)[:ARM_JOINTS])
        qa, qda = np.array(q[:ARM_JOINTS]), np.array(qd[:ARM_JOINTS])
        tau_null = cfg.nullspace_stiffness * (self.rest_q - qa) - cfg.nullspace_damping * qda
        # Null-space projector I - J^T (J J^T + eps I)^-1 J (damped: safe near singularities).
        proj = _EYE_ARM - jac.T @ np.linalg.solve(jac @ jac.T + _EPS_6, jac)
        tau = jac.T @ f + bias + proj @ tau_null - cfg.joint_damping_nm_s_per_rad * qda
        c.setJointMotorControlArray(self.uid, self.arm, pb.TORQUE_CONTROL, forces=tau.tolist())

    @property
    def target(self) -> Pose:
        return self._target

    @target.setter
    def target(self, pose: Pose) -> None:
        self._target = pose
        self._target_p = pose.p.copy()
        self._target_xyzw = pose.q_xyzw

    def gel_touching(self, other_uid: int | None = None) -> bool:
        """Whether PyBullet reports a contact on the gel pad (with ``other_uid``, or with anything). The
        physics' answer, so it holds with the tactile sensor off too (a touch-off env still says whether
        the part is held)."""
        kw = {} if other_uid is None else {"bodyB": other_uid}
        return bool(self.world.pb.getContactPoints(bodyA=self.uid, linkIndexA=self.gel_link, **kw))

    def contact_force_with(self, other_uid: int) -> float:
        """Total normal force (N) between the robot (any link) and another body."""
        return float(sum(cp[9] for cp in self.world.pb.getContactPoints(bodyA=self.uid, bodyB=other_uid)))


def _rotvec_between(target_xyzw, current_xyzw) -> np.ndarray:
    """Rotation vector of target * current^-1 (both xyzw), without scipy's per-call overhead."""
    x1, y1, z1, w1 = target_xyzw
    x2, y2, z2, w2 = current_xyzw
    x2, y2, z2 = -x2, -y2, -z2  # conjugate
    w = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    v = np.array([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                  w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                  w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])
    if w < 0:
        w, v = -w, -v
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        return 2.0 * v
    return v * (2.0 * math.atan2(n, w) / n)
