"""Lightbulb screwing: seat the shell in the socket mouth, then screw the bulb in until it seats.

The screw thread is a mechanism, not contact geometry (PyBullet has no helical joint, and the
meshed thread is far too fine to collide): an invisible, collision-free helper body at the socket
axis carries a prismatic (z) and a revolute (z) joint coupled at the thread pitch
(dz = pitch / 2 pi * dyaw, right-handed). The thread *engages* only when the bulb
rests aligned on the socket's thread-stop ledge (shell inside the mouth, on the axis within the
bore clearance, upright): the helper's joints are set to the bulb's pose, the bulb is fixed to the
helper's last link, and the ledge stops colliding with the bulb. From then on turning the bulb
advances it at the pitch, and the revolute joint's friction motor resists turning with a torque
that rises with the square of the screwing progress. The thread phase is not modelled: it engages
at whatever yaw the bulb lands with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as pb
from scipy.spatial.transform import Rotation

from tasks.base import DOWN, action_towards, grasp_in_hand, load_asset, register_task, set_asset_pose
from tasks.insertion import InsertionTask, SpiralInsertExpert
from tacsim.transforms import Pose


@register_task("tacsim/LightbulbScrewing-v0", max_episode_steps=600)
class LightbulbScrewing(InsertionTask):
    """**Task description**: the robot holds an E27 P45 ("golf ball") lightbulb (45 mm glass, 80 mm
    long, 24 g) by its glass at the widest part, between the GelSight gel and the opposite finger,
    above a fixed lampholder. Put the threaded shell into the socket mouth (0.4 mm radial clearance)
    until it rests on the thread, then screw it in (clockwise seen from above, 3.63 mm pitch, about
    1.5 turns, regrasping as the wrist runs out of range) until the foot contact touches the socket
    floor. (An A60 bulb's 60 mm glass does not fit the hand: the sensor leaves a 56 mm opening.)
    Episodes last up to 600 control steps (30 s).

    **Randomizations**:
      - socket position: x in [0.47, 0.53] m, y in [-0.04, 0.04] m (its yaw does not matter);
      - grasp: bulb offset along the jaw +-2 mm, foot tip 56-60 mm below the tcp (the glass's
        widest part, 57.5 mm above the foot tip, lies on the gel), tilt about the closing axis
        +-2 deg;
      - start: foot tip 40-70 mm above the mouth, +-40 mm laterally.

    **Success conditions**:
      - aligned (A): the thread is engaged (the shell rests on the thread inside the mouth, within
        1 mm of the axis and 4 deg of upright, which engages the screw mechanism);
      - success (I): fully seated: the bulb within 0.5 mm of its seated height (electrical
        continuity).
    """

    eval_max_steps = 770  # 2 x the expert's p95 380 steps over seeds 1000-1049 (tasks.base.Task)
    lost_part_steps = 140  # 2 x the longest regrasp gap in a success, 68 steps (tasks.base.Task)
    scene_objects = ("bulb_socket", "lightbulb")

    # Grasp only: the socket carries the screw mechanism's constraint.
    perturbations = ("grasp",)
    grasp_limits = (5.0, 2.0, 10.0)
    instruction = "screw the lightbulb into the socket"
    grip_force_n = 15.0         # about 0.6 mm into the 4 mm gel (its foundation force over the bulb)
    resist_base_nm = 0.02
    resist_seated_nm = 0.15

    def load_scene(self, world, robot) -> None:
        import assets
        self.params = assets.LightbulbParams(bulb_diameter_mm=45.0, overall_length_mm=80.0, glass_mass_g=12.0,
                                             engagement_depth_mm=14.6)
        self.socket_asset = assets.build_asset("bulb_socket", self.params)
        self.part_asset = assets.build_asset("lightbulb", self.params)
        f = self.socket_asset.facts
        self.pitch_m = f["thread_pitch_mm"] / 1000.0
        self.seated_z = f["seated_origin_z_mm"] / 1000.0
        self.engaged_z = f["engaged_origin_z_mm"] / 1000.0
        shell_bottom = self.part_asset.facts["thread_start_z_mm"] / 1000.0
        self.mouth_z = f["mouth_z_mm"] / 1000.0
        # Insertion frame: the bulb origin (foot tip) there puts the shell's lower edge at the mouth.
        self.mouth_in_socket = Pose([0.0, 0.0, self.mouth_z - shell_bottom])
        self.depth_m = self.mouth_in_socket.p[2] - self.engaged_z
        self.clearance_mm = self.params.socket_clearance_mm
        self.target_body = load_asset(world, self.socket_asset, self.scene_objects[0], Pose([0.5, 0, 0]), fixed=True)
        self.part_body = load_asset(world, self.part_asset, self.scene_objects[1], Pose([0.3, 0.3, 0.2]))
        import assets as _a
        self.stop_link = _a.pybullet_link_index(self.target_body.uid, f["thread_stop_link"], world.pb._client)
        # Glass on silicone grips (Bullet multiplies friction values: 0.8 with the gel's 1.0, 0.32
        # with the porcelain's 0.4).
        world.pb.changeDynamics(self.target_body.uid, -1, lateralFriction=0.4)
        world.pb.changeDynamics(self.part_body.uid, -1, lateralFriction=0.8)
        # Bullet's friction is a velocity constraint: with the soft gel contact a held bulb creeps
        # (5 mm over 100 steps of spiral search). A friction anchor holds a sticking contact point.
        world.pb.changeDynamics(self.part_body.uid, -1, frictionAnchor=1)
        # A flat pad on a round glass is a point contact: torsional (spinning) friction is what keeps
        # the bulb from pivoting about the closing axis. Bullet combines spin_a * friction_b +
        # spin_b * friction_a (0.18 m here): far above a real gel patch's few millimetres, a stand-in
        # for the contact area a point contact lacks. (Bullet installs the spinning row only where
        # the rolling friction is non-zero.)
        world.pb.changeDynamics(self.part_body.uid, -1, spinningFriction=0.1, rollingFriction=0.001)
        for link in (robot.gel_link, *robot.fingers):
            world.pb.changeDynamics(robot.uid, link, spinningFriction=0.1)
        self.socket_pose = Pose([0.5, 0, 0])
        c = world.pb
        # Screw helper: fixed base, prismatic z then revolute z, no collision, no visuals.
        inertia = [1e-5, 1e-5, 1e-5]
        self.screw = c.createMultiBody(
            baseMass=0, basePosition=[0.5, 0, -1.0], linkMasses=[0.01, 0.01], linkCollisionShapeIndices=[-1, -1],
            linkVisualShapeIndices=[-1, -1], linkPositions=[[0, 0, 0], [0, 0, 0]],
            linkOrientations=[[0, 0, 0, 1]] * 2, linkInertialFramePositions=[[0, 0, 0]] * 2,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * 2, linkParentIndices=[0, 1],
            linkJointTypes=[pb.JOINT_PRISMATIC, pb.JOINT_REVOLUTE], linkJointAxis=[[0, 0, 1], [0, 0, 1]])
        for j in (0, 1):
            # Separate calls: in PyBullet 3.2.7 one changeDynamics call with both localInertiaDiagonal
            # and activationState drops the inertia, and a revolute joint of zero inertia never turns.
            c.changeDynamics(self.screw, j, localInertiaDiagonal=inertia)
            c.changeDynamics(self.screw, j, linearDamping=0, angularDamping=0,
                             activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING)
        self._z0 = self._yaw0 = 0.0
        self._fix = None
        self._disengage()

    def target_frame(self) -> Pose:
        return self.socket_pose * self.mouth_in_socket

    def initialize_episode(self, rng, options) -> None:
        c = self.world.pb
        self._disengage()
        self.socket_pose = Pose([self.placement(rng, 0.47, 0.53), self.placement(rng, -0.04, 0.04), 0.0])
        set_asset_pose(self.world, self.target_body, self.socket_asset, self.socket_pose)
        c.resetBasePositionAndOrientation(self.screw, self.socket_pose.p.tolist(), [0, 0, 0, 1])
        mouth = self.target_frame().p
        obj_in_tcp = self.sample_grasp(rng, (2.0, 0.0), 2.0, (0.056, 0.060))
        # Start with the wrist near one end of joint 7's range so the first turn is long.
        start = Pose.from_rotation(mouth + [self.placement(rng, -0.04, 0.04), self.placement(rng, -0.04, 0.04), 0.0],
                                   Rotation.from_euler("z", 2.2) * DOWN)
        start = Pose(start.p + [0, 0, obj_in_tcp.p[2] + self.placement(rng, 0.04, 0.07)], start.q)
        grasp_in_hand(self, self.part_body, self.part_asset, obj_in_tcp, start, 0.045)

    # -- the thread ----------------------------------------------------------------------------
    def _bulb_in_socket(self) -> Pose:
        from tasks.base import asset_pose
        return self.socket_pose.inv() * asset_pose(self.world, self.part_body, self.part_asset)

    def _engage_ready(self) -> bool:
        rel = self._bulb_in_socket()
        lateral = float(np.linalg.norm(rel.p[:2]))
        return (rel.p[2] < self.engaged_z + 0.5e-3 and lateral < 1e-3 and self._tilt_deg(rel) < 4.0)

    def _engage(self) -> None:
        c = self.world.pb
        rel = self._bulb_in_socket()
        yaw = float(rel.rotation.as_euler("zyx")[0])
        # Joint values that put the helper's last link on the bulb's axis point, at its yaw.
        c.resetJointState(self.screw, 0, float(rel.p[2]), 0.0)
        c.resetJointState(self.screw, 1, yaw, 0.0)
        self._z0, self._yaw0 = float(rel.p[2]), yaw
        # Turning in (yaw decreasing) stops where the bulb seats; unscrewing stops at the engagement.
        yaw_seat = yaw - (self._z0 - self.seated_z) * 2 * math.pi / self.pitch_m
        c.changeDynamics(self.screw, 1, jointLowerLimit=yaw_seat, jointUpperLimit=yaw + 0.3)
        s = c.getLinkState(self.screw, 1, computeForwardKinematics=True)
        link_w = Pose.from_xyzw(s[4], s[5])
        bp, bq = c.getBasePositionAndOrientation(self.part_body.uid)
        in_link = link_w.inv() * Pose.from_xyzw(bp, bq)
        self._fix = c.createConstraint(self.screw, 1, self.part_body.uid, -1, pb.JOINT_FIXED, [0, 0, 0],
                                       in_link.p.tolist(), [0, 0, 0], parentFrameOrientation=in_link.q_xyzw.tolist())
        c.changeConstraint(self._fix, maxForce=300)
        c.setCollisionFilterPair(self.part_body.uid, self.target_body.uid, -1, self.stop_link, 0)
        self.engaged = True

    def _disengage(self) -> None:
        c = self.world.pb
        if self._fix is not None:
            c.removeConstraint(self._fix)
            self._fix = None
        c.setCollisionFilterPair(self.part_body.uid, self.target_body.uid, -1, self.stop_link, 1)
        c.resetJointState(self.screw, 0, 0.0, 0.0)
        c.resetJointState(self.screw, 1, 0.0, 0.0)
        # The same helper state in every episode, engaged before or not: Bullet's solver iterates
        # over all constraints to one residual, so a stale motor or limit here changes the arm's
        # trajectory (seed 1012 failed after seed 1011 and succeeded on its own).
        c.changeDynamics(self.screw, 1, jointLowerLimit=-100.0, jointUpperLimit=100.0)
        c.setJointMotorControl2(self.screw, 0, pb.VELOCITY_CONTROL, targetVelocity=0.0, force=300.0)
        c.setJointMotorControl2(self.screw, 1, pb.VELOCITY_CONTROL, targetVelocity=0.0, force=self.resist_base_nm)
        self.engaged = False
        self.progress = 0.0

    def substep(self) -> None:
        if not self.engaged:
            if self._engage_ready():
                self._engage()
            return
        c = self.world.pb
        yaw = c.getJointState(self.screw, 1)[0]
        # Right-handed thread: the prismatic joint follows the revolute one at the pitch (a stiff,
        # force-limited position motor: implicit, so it stays stable against the arm's push).
        z_t = float(np.clip(self._z0 + self.pitch_m * (yaw - self._yaw0) / (2 * math.pi),
                            self.seated_z, self._z0 + 2e-3))
        c.setJointMotorControl2(self.screw, 0, pb.POSITION_CONTROL, targetPosition=z_t, force=300.0,
                                positionGain=0.5, velocityGain=1.0)
        z = c.getJointState(self.screw, 0)[0]
        self.progress = float(np.clip((self.engaged_z - z) / (self.engaged_z - self.seated_z), 0.0, 1.0))
        # Thread friction: an implicit friction motor on the revolute joint, rising as it seats.
        self.world.pb.setJointMotorControl2(self.screw, 1, pb.VELOCITY_CONTROL, targetVelocity=0.0,
                                            force=self.resist_base_nm + self.resist_seated_nm * self.progress ** 2)

    def evaluate(self) -> dict:
        ev = super().evaluate()
        rel = self._bulb_in_socket()
        seated = bool(self.engaged and rel.p[2] < self.seated_z + 0.5e-3)
        aligned = bool(self.engaged)
        if seated:
            phase = "success"
        elif aligned:
            phase = "interaction"
        else:
            phase = ev["phase"] if ev["phase"] in ("approach", "pre-contact", "alignment") else "alignment"
        ev.update(phase=phase, aligned=aligned, success=seated, engaged=self.engaged,
                  screw_progress=self.progress, turns_left=max(0.0, (rel.p[2] - self.seated_z) / self.pitch_m))
        return ev

    def constructed_states(self) -> list[dict]:
        return [dict(name="above the mouth", z=self.mouth_z + 0.02, engage=False, aligned=False, success=False),
                dict(name="on the thread stop, engaged", z=self.engaged_z, engage=True, aligned=True, success=False),
                dict(name="seated", z=self.seated_z, engage=True, aligned=True, success=True)]

    def apply_constructed_state(self, case: dict) -> None:
        self._disengage()
        set_asset_pose(self.world, self.part_body, self.part_asset, self.socket_pose * Pose([0, 0, case["z"]]))
        if case["engage"]:
            self._engage()

    def make_expert(self, rng):
        return ScrewExpert(self, rng)


@dataclass
class ScrewExpert(SpiralInsertExpert):
    """Spiral-search the shell into the mouth (as for pegs), then screw it in as a person does with
    two fingers: turn the wrist clockwise about the bulb's axis, following the bulb down the thread;
    near the end of the wrist's range open the hand, turn back, close on the glass again (until the
    fingers stop: the grip is felt), and repeat until the bulb seats."""

    press_n: float = 1.5            # a light press: the shell drags on the rim with less friction lag
    spiral_step_mm: float = 0.3
    turn_lead_rad: float = 0.4      # the hand told to be ahead of the bulb by the most the controller takes
    unwind_rad_per_step: float = 0.4
    turn_per_grasp_rad: float = 5.0
    q7_limit: float = 2.75          # joint 7 turns in [-2.97, 2.97] rad
    open_width_m: float = 0.054

    def __post_init__(self) -> None:
        super().__post_init__()
        self.hand_in_bulb = None    # tcp in the bulb's upright, yawed frame while holding it
        self.turned = 0.0

    def _bulb_flat(self) -> Pose:
        """The bulb's origin with its yaw only (the screw turns it about the vertical)."""
        b = self.task.part_pose()
        x = b.rotation.apply([1.0, 0.0, 0.0])
        return Pose.from_rotation(b.p, Rotation.from_euler("z", math.atan2(x[1], x[0])))

    def _grasped(self) -> None:
        robot = self.task.robot
        rel = self._bulb_flat().inv() * robot.tcp_pose()
        z = rel.rotation.apply([1.0, 0.0, 0.0])
        # Keep the offset and the relative yaw; the hand stays pointing straight down.
        self.hand_in_bulb = Pose.from_rotation(rel.p, Rotation.from_euler("z", math.atan2(z[1], z[0])) * DOWN)
        self.turned = 0.0
        self._yaw_seen = self._yaw(self._bulb_flat())

    @staticmethod
    def _yaw(flat: Pose) -> float:
        return float(flat.rotation.as_euler("zyx")[0])

    def act(self, obs, info) -> np.ndarray:
        t, robot = self.task, self.task.robot
        if info.get("success"):
            return action_towards(robot, robot.target, -1.0)
        if not t.engaged:
            return super().act(obs, info)
        if self.stage not in ("turn", "release", "unwind", "regrasp"):
            self._grasped()
            self._go("turn")
        self.steps_in_stage += 1
        q7 = robot.joint_q()[6]
        flat = self._bulb_flat()
        open_cmd = robot._width_to_cmd(self.open_width_m)
        if self.stage == "turn":
            if q7 > self.q7_limit or self.turned > self.turn_per_grasp_rad or self.steps_in_stage > 120:
                self._go("release")
            # Clockwise seen from above (the thread's hand): ahead of where the bulb is, the hand
            # following it down the thread.
            yaw = self._yaw(flat)
            self.turned += (self._yaw_seen - yaw + math.pi) % (2 * math.pi) - math.pi
            self._yaw_seen = yaw
            ahead = Pose.from_rotation(flat.p, Rotation.from_euler("z", -self.turn_lead_rad) * flat.rotation)
            return action_towards(robot, ahead * self.hand_in_bulb, -1.0)
        held = flat * self.hand_in_bulb
        if self.stage == "release":
            if robot.gripper_width() > self.open_width_m - 0.003 or self.steps_in_stage > 10:
                self._go("unwind")
            return action_towards(robot, robot.target, open_cmd)
        # Open (unwind) or closing (regrasp): centred on the axis at the holding height.
        centred = Pose.from_rotation([flat.p[0], flat.p[1], held.p[2]], robot.target.rotation)
        if self.stage == "unwind":
            if q7 < -self.q7_limit + 0.2 or self.steps_in_stage > 70:
                self._go("regrasp")
                self._width_seen = robot.gripper_width()
            turn = Rotation.from_euler("z", self.unwind_rad_per_step)
            return action_towards(robot, Pose.from_rotation(centred.p, turn * centred.rotation), open_cmd)
        # regrasp: close on the glass until the fingers stop moving.
        w = robot.gripper_width()
        if self.steps_in_stage > 3 and abs(w - self._width_seen) < 2e-4 and w < self.open_width_m - 0.004:
            self._grasped()
            self._go("turn")
        self._width_seen = w
        return action_towards(robot, centred, -1.0)
