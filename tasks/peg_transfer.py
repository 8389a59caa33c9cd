"""Peg transfer (FLS-style): lift a held ring off one post, carry it over and drop it on another."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from tasks.base import DOWN, action_towards, grasp_in_hand, load_asset, register_task, set_asset_pose
from tasks.insertion import InsertionTask, SpiralInsertExpert
from tacsim.transforms import Pose


@register_task("tacsim/PegTransfer-v0", max_episode_steps=250)
class PegTransfer(InsertionTask):
    """**Task description**: a peg-transfer board carries two groups of six posts (5 mm diameter,
    30 mm tall). The robot holds a ring-shaped peg (16 mm outer diameter, 6 mm tall, 2 g, bore with
    1 mm radial clearance) by its rim between the GelSight gel and the opposite finger; the ring sits
    part-way down a post of one group. Lift it off, carry it to the red post of the other group (the
    target: the only red post, named so in the instruction "move the ring to the red post"), thread it
    over that post (1 mm clearance) and let go, so that it drops to the foot of the post.

    **Randomizations**:
      - board position: x in [0.47, 0.53] m, y in [-0.03, 0.03] m; yaw in [-15, 15] deg;
      - source post: any of the six posts of a random group; target post: any of the three posts of
        the other group in the same row (the sensor housing then points out of the grid at both);
      - grasp: ring offset along the jaw +-1.5 mm, ring underside 7-9 mm below the tcp, tilt about
        the closing axis +-2 deg;
      - start: the ring's underside 12-18 mm above the board top, around the source post (off its
        axis by up to 0.5 mm).

    **Success conditions**:
      - aligned (A): the target post is inside the ring (the ring's underside more than 1 mm below
        the post top, less than 2 mm off its axis, tilt < 10 deg);
      - success (I): seated: aligned, the ring's underside within 2 mm of the board top, and
        released by the protocol: the hand let go of the ring while it was on the target post (the
        last step the gripper touched it, the post was inside the bore: more than 1 mm deep, less
        than 2 mm off its axis, any tilt). A ring let go anywhere else is
        dropped (``released`` false; the failure ``dropped_part``), even if it lands on the post.
    """

    eval_max_steps = 180  # 2 x the expert's p95 90 steps over seeds 1000-1049 (tasks.base.Task)
    scene_objects = ("peg_transfer_board", "ring")

    # The ring starts around its source post on the same board as the target: a board jump or a
    # height change would move the post through the held ring, and the ring's 1 mm clearance on the
    # post leaves little room for a grasp change (a 10 deg tilt would put the post through it).
    perturbations = ("grasp",)
    grasp_limits = (3.0, 1.0, 2.0)

    instruction = "move the ring to the red post"
    releases_part = True        # the protocol lets go of the ring; evaluate() tells its release from a drop
    target_rgba = (0.85, 0.08, 0.06, 1.0)
    target_marker_radius_mm = 2.8   # a red sleeve over the target post (5 mm): visual only, inside the bore
    precontact_distance_m = 0.03
    seat_tolerance_m = 0.002
    grip_force_n = 8.0
    ring_sim_mass_kg = 0.02

    def load_scene(self, world, robot) -> None:
        import assets
        self.params = assets.PegTransferParams()
        self.board_asset = assets.build_asset("peg_transfer_board", self.params)
        self.part_asset = assets.build_asset("transfer_ring", self.params)
        f = self.board_asset.facts
        self.posts = np.asarray(f["post_centers_mm"], float) / 1000.0
        self.top_z = f["top_z_mm"] / 1000.0
        self.post_top_z = f["post_top_z_mm"] / 1000.0
        self.depth_m = self.post_top_z - self.top_z
        self.clearance_mm = float(self.params.clearance_mm)
        self.target_body = load_asset(world, self.board_asset, self.scene_objects[0], Pose([0.5, 0, 0]), fixed=True)
        self.part_body = load_asset(world, self.part_asset, self.scene_objects[1], Pose([0.3, 0.3, 0.1]))
        world.pb.changeDynamics(self.target_body.uid, -1, lateralFriction=0.3)
        world.pb.changeDynamics(self.part_body.uid, -1, lateralFriction=1.0)
        # A 2 g ring squeezed between the fingers (mass ratio ~1:100) lets the solver push the pads
        # through its thin wall: simulate it at 20 g (inertia scaled alike), still light for the arm.
        info = world.pb.getDynamicsInfo(self.part_body.uid, -1)
        scale = self.ring_sim_mass_kg / info[0]
        world.pb.changeDynamics(self.part_body.uid, -1, mass=self.ring_sim_mass_kg,
                                localInertiaDiagonal=[v * scale for v in info[2]])
        self.board_pose = Pose([0.5, 0, 0])
        self.source, self.target = 0, len(self.posts) - 1
        # The target post's colour: a red sleeve moved onto it each episode, render-only (the cameras see
        # it, the physics does not: World.add_marker), so the target is observable, not only drawn.
        world.add_marker("target_post", "cylinder", (self.target_marker_radius_mm / 1000.0, self.depth_m),
                         rgba=self.target_rgba)
        self._held_on_target = False

    def post_frame(self, i: int) -> Pose:
        """World frame at the top centre of post ``i``, z up."""
        x, y = self.posts[i]
        return self.board_pose * Pose([x, y, self.post_top_z])

    def target_frame(self) -> Pose:
        return self.post_frame(self.target)

    def initialize_episode(self, rng, options) -> None:
        yaw = math.radians(self.placement(rng, -15, 15))
        self.board_pose = Pose.from_rotation([self.placement(rng, 0.47, 0.53), self.placement(rng, -0.03, 0.03), 0.0],
                                             Rotation.from_euler("z", yaw))
        set_asset_pose(self.world, self.target_body, self.board_asset, self.board_pose)
        n = len(self.posts) // 2
        group = int(rng.integers(2))
        self.source = group * n + int(rng.integers(n))
        cols = self.params.post_columns
        row = (self.source - group * n) // cols
        self.target = (1 - group) * n + row * cols + int(rng.integers(cols))
        self.world.set_marker_pose("target_post", self.target_frame() * Pose([0.0, 0.0, -self.depth_m / 2]))
        self._held_on_target = False
        obj_in_tcp = self.sample_grasp(rng, (1.5, 0.0), 2.0, (0.007, 0.009))
        r, a = 0.0005 * math.sqrt(rng.uniform()), rng.uniform(0, 2 * math.pi)
        h = rng.uniform(0.012, 0.018) - self.depth_m
        ring = self.post_frame(self.source) * Pose([r * math.cos(a), r * math.sin(a), h])
        # The ring (tilted by the grasp) around the source post.
        # The sensor housing reaches 32 mm out from the jaw's centre along the closing axis (tcp +y)
        # and lower than the ring, past the neighbouring row (30 mm pitch): point it out of the grid,
        # away from the other row (source and target share a row, so it stays out at both posts).
        out = 1.0 if self.posts[self.source][1] > 0 else -1.0
        rot = Rotation.from_euler("z", yaw + (math.pi if out > 0 else 0.0)) * DOWN
        tcp = Pose.from_rotation(ring.p - rot.apply(obj_in_tcp.p), rot)
        grasp_in_hand(self, self.part_body, self.part_asset, obj_in_tcp, tcp,
                      self.params.ring_outer_diameter_mm / 1000.0)

    def _target_post_contact_n(self) -> float:
        """Ring-board normal force at contacts within 15 mm of the target post's axis."""
        axis = self.target_frame().p[:2]
        cps = self.world.pb.getContactPoints(bodyA=self.part_body.uid, bodyB=self.target_body.uid)
        return float(sum(c[9] for c in cps if np.linalg.norm(np.asarray(c[6][:2]) - axis) < 0.015))

    def gripper_touching(self) -> bool:
        return bool(self.world.pb.getContactPoints(bodyA=self.robot.uid, bodyB=self.part_body.uid))

    def _aligned(self, rel: Pose) -> bool:
        depth, lateral = float(-rel.p[2]), float(np.linalg.norm(rel.p[:2]) * 1000.0)
        return bool(depth > 1e-3 and lateral < self.align_tolerance_mm and self._tilt_deg(rel) < 10.0)

    def _threaded(self, rel: Pose) -> bool:
        """The target post inside the ring's bore (tilt free: the opening fingers may tip the ring, which
        cannot leave the post but upwards)."""
        return bool(-rel.p[2] > 1e-3 and np.linalg.norm(rel.p[:2]) * 1000.0 < self.align_tolerance_mm)

    def after_control_step(self) -> None:
        # Where the ring was the last time the hand touched it: threaded on the target post (a release) or
        # not (a drop).
        if self.gripper_touching():
            self._held_on_target = self._threaded(self.part_in_target())

    def evaluate(self) -> dict:
        rel = self.part_in_target()
        depth = float(-rel.p[2])
        lateral = float(np.linalg.norm(rel.p[:2]) * 1000.0)
        tilt = self._tilt_deg(rel)
        aligned = self._aligned(rel)
        touching = self.gripper_touching()
        released = bool(not touching and self._held_on_target)
        seated = bool(aligned and depth >= self.depth_m - self.seat_tolerance_m and released)
        if seated:
            phase = "success"
        elif aligned:
            phase = "interaction"
        elif self._target_post_contact_n() > 0.0:
            phase = "alignment"
        elif np.linalg.norm(rel.p) < self.precontact_distance_m:
            phase = "pre-contact"
        else:
            phase = "approach"
        return {"phase": phase, "aligned": aligned, "success": seated, "insertion_depth_mm": depth * 1000.0,
                "lateral_error_mm": lateral, "tilt_deg": tilt, "released": released,
                "source_post": int(self.source), "target_post": int(self.target)}

    def constructed_states(self) -> list[dict]:
        d = self.depth_m
        return [dict(name="above the target post", offset=(0.0, 0.0, 0.02), aligned=False, success=False),
                dict(name="beside the post", offset=(0.012, 0.0, -0.01), aligned=False, success=False),
                dict(name="threaded 10 mm", offset=(0.0, 0.0, -0.01), aligned=True, success=False),
                dict(name="seated, released", offset=(0.0, 0.0, -d), aligned=True, success=True),
                # Let go somewhere else and fallen onto the post: a drop, not the protocol's release.
                dict(name="seated, dropped elsewhere", offset=(0.0, 0.0, -d), aligned=True, success=False,
                     released_on_target=False)]

    def apply_constructed_state(self, case: dict) -> None:
        # Open the hand well away first, so that "released" holds in the constructed states.
        self.robot.reset(tcp_pose=Pose.from_rotation(self.board_pose.p + [0, 0, 0.3], DOWN))
        self.world.pb.performCollisionDetection()
        set_asset_pose(self.world, self.part_body, self.part_asset, self.target_frame() * Pose(case["offset"]))
        self.world.pb.performCollisionDetection()
        # As if the hand had let go of it there (or, for a drop, somewhere else).
        self._held_on_target = bool(case.get("released_on_target", case["aligned"]))

    def make_expert(self, rng):
        return TransferExpert(self, rng)


@dataclass
class TransferExpert(SpiralInsertExpert):
    """Lift the ring straight up clear of the source post (slowly, and hold there ``lift_hold_steps``
    before any sideways move: a policy that copies the timing a little early must not drag the ring off
    its post), then the insertion expert's approach: above a coarse
    estimate of the target post (off by up to ``estimate_error_mm``), down to contact, spiral while
    pressing lightly until the ring drops over the post; then centre it on the post and push it
    ``release_depth_m`` down, open the hand (it slides down the post under gravity) and back away.
    Pushing the ring further down in the hand jams it: the rim grasp is a pivot, and a ring that
    tilts by more than about 10 deg wedges on the post (the classic jamming of a short peg)."""

    lift_clearance_m: float = 0.02
    lift_speed: float = 0.3
    lift_hold_steps: int = 3
    release_depth_m: float = 0.005
    press_n: float = 1.5

    def __post_init__(self) -> None:
        super().__post_init__()
        self.stage = "lift"

    def act(self, obs, info) -> np.ndarray:
        t, robot = self.task, self.task.robot
        part = t.part_pose()
        board_top = (t.board_pose * Pose([0, 0, t.top_z])).p[2]
        if self.stage == "lift":
            self.steps_in_stage += 1
            goal_z = t.post_top_z + board_top - t.top_z + self.lift_clearance_m
            if part.p[2] > goal_z - 0.002:
                self._go("lifted")
            goal = self._tcp_for_part(Pose(part.p + [0, 0, min(0.02, goal_z + 0.003 - part.p[2])], part.q))
            return action_towards(robot, goal, -1.0, max_speed=self.lift_speed)
        if self.stage == "lifted":
            self.steps_in_stage += 1
            if self.steps_in_stage >= self.lift_hold_steps:
                self._go("above")
            return action_towards(robot, robot.target, -1.0)
        if self.stage == "insert":
            self.steps_in_stage += 1
            # Threaded: the post is inside the bore, so its axis is where the ring is centred when
            # the contact force vanishes; the expert reads it from the privileged state instead of
            # dithering (pushing along the estimate would drag the ring on the post and jam it).
            true = t.target_frame()
            rel = true.inv() * part
            # Release at the depth, or earlier when the ring stops going down (caught on the post's
            # side): past 2 mm the post is inside the bore, and the free ring slides down by itself.
            # A rising force means it caught: pushing on would tilt it in the grasp until it wedges.
            caught = info["ft_force_n"] > 3.0 or self.steps_in_stage > 12
            if -rel.p[2] > self.release_depth_m or (caught and -rel.p[2] > 0.002):
                self._go("release")
            self.estimate = true
            goal = self._tcp_for_part(self._part_goal([0.0, 0.0, rel.p[2] - 0.004]))
            return action_towards(robot, goal, -1.0, max_speed=0.25)
        if self.stage == "release":
            self.steps_in_stage += 1
            if self.steps_in_stage > 8:
                self._go("retreat")
            return action_towards(robot, robot.target, 1.0)
        if self.stage == "retreat":
            self.steps_in_stage += 1
            tcp = robot.tcp_pose()
            return action_towards(robot, Pose(tcp.p + [0, 0, 0.01], robot.target.q), 1.0, max_speed=0.5)
        return super().act(obs, info)
