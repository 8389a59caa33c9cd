"""What peg-in-hole and plug insertion share: a held part, a fixed counterpart, a spiral-search expert.

The part starts in the hand (a sampled grasp offset and tilt); the counterpart lies on the table at
a sampled pose. The expert knows the part's pose in the hand (privileged) but only a *coarse*
estimate of the target, off by up to ``estimate_error_mm`` (more than the clearance, about what a
camera gives here): it lowers the part until the wrist force reports contact, then presses lightly
and moves along an Archimedean spiral until the part drops into the hole (felt as the tcp sinking),
then pushes it home with a bounded force. That is the search a person does by feel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from tasks.base import DOWN, Expert, Task, action_towards, asset_pose
from tacsim.transforms import Pose


class InsertionTask(Task):
    """Base for tasks that insert a held part into a fixed counterpart along world -z.

    Subclasses set ``part_body``/``part_asset``/``target_body`` in ``load_scene`` and implement
    ``target_frame()`` (world pose of the insertion frame: origin at the hole mouth centre, z up, the
    part's asset frame coinciding with it when the part sits at the mouth) and ``depth_m``.
    """

    clearance_mm = 0.0
    depth_m = 0.0
    align_tolerance_mm = 2.0    # lateral limit of "aligned" (the part's reference point vs the axis)
    success_fraction = 0.9      # of the full insertion depth
    precontact_distance_m = 0.03
    yaw_symmetry_rad: float | None = None  # None: round (yaw free); else the part's symmetry angle

    def __init__(self, estimate_error_mm: float = 2.0, **kw):
        super().__init__(**kw)
        if not (math.isfinite(estimate_error_mm) and estimate_error_mm >= 0):
            raise ValueError(f"estimate_error_mm must be >= 0, got {estimate_error_mm!r}")
        self.estimate_error_mm = float(estimate_error_mm)

    def target_frame(self) -> Pose:
        raise NotImplementedError

    def part_pose(self) -> Pose:
        return asset_pose(self.world, self.part_body, self.part_asset)

    def part_in_target(self) -> Pose:
        return self.target_frame().inv() * self.part_pose()

    def insertion_depth_m(self) -> float:
        """How far the part's reference point is below the mouth (m)."""
        return float(-self.part_in_target().p[2])

    def lateral_error_mm(self) -> float:
        return float(np.linalg.norm(self.part_in_target().p[:2]) * 1000.0)

    def part_contact_n(self) -> float:
        """Normal force between the held part and the counterpart (what a wrist F/T sensor feels)."""
        cps = self.world.pb.getContactPoints(bodyA=self.part_body.uid, bodyB=self.target_body.uid)
        return float(sum(c[9] for c in cps))

    def evaluate(self) -> dict:
        rel = self.part_in_target()
        depth = -rel.p[2]
        lateral = float(np.linalg.norm(rel.p[:2]) * 1000.0)
        tilt = self._tilt_deg(rel)
        contact = self.part_contact_n() > 0.0
        aligned = bool(depth > 1e-3 and lateral < self.align_tolerance_mm and tilt < 10.0)
        success = bool(aligned and depth >= self.success_fraction * self.depth_m)
        if success:
            phase = "success"
        elif aligned:
            phase = "interaction"
        elif contact:
            phase = "alignment"
        elif np.linalg.norm(rel.p) < self.precontact_distance_m:
            phase = "pre-contact"
        else:
            phase = "approach"
        return {"phase": phase, "aligned": aligned, "success": success, "insertion_depth_mm": depth * 1000.0,
                "lateral_error_mm": lateral, "tilt_deg": tilt}

    @staticmethod
    def _tilt_deg(rel: Pose) -> float:
        z = rel.rotation.apply([0.0, 0.0, 1.0])
        return math.degrees(math.acos(float(np.clip(z[2], -1.0, 1.0))))

    def contact_readings(self) -> dict:
        return {"ft_force_n": self.part_contact_n()}

    def make_expert(self, rng):
        return SpiralInsertExpert(self, rng)

    def constructed_states(self) -> list[dict]:
        """Part placements (offsets in the insertion frame) with the expected (aligned, success)."""
        d = self.depth_m
        return [dict(name="above the mouth", offset=(0.0, 0.0, 0.02), aligned=False, success=False),
                dict(name="beside the hole", offset=(0.006, 0.0, -0.005), aligned=False, success=False),
                dict(name="entered 5 mm", offset=(0.0, 0.0, -0.005), aligned=True, success=False),
                dict(name="fully inserted", offset=(0.0, 0.0, -d), aligned=True, success=True)]

    def apply_constructed_state(self, case: dict) -> None:
        from tasks.base import set_asset_pose
        set_asset_pose(self.world, self.part_body, self.part_asset, self.target_frame() * Pose(case["offset"]))


@dataclass
class SpiralInsertExpert(Expert):
    """Move above a coarse target estimate, descend to contact, spiral while pressing, insert."""

    press_n: float = 3.0
    insert_press_n: float = 5.0  # the push home: a force, not a depth (see the insert stage)
    spiral_pitch_mm: float = 0.5
    spiral_step_mm: float = 0.5
    drop_mm: float = 1.0
    hover_m: float = 0.015

    jump_detect_m: float = 0.005
    height_margin_when_unknown_m: float = 0.025

    def __post_init__(self) -> None:
        t = self.task
        r = t.estimate_error_mm * math.sqrt(self.rng.uniform()) / 1000.0
        a = self.rng.uniform(0, 2 * math.pi)
        frame = t.target_frame()
        self.estimate = frame * Pose([r * math.cos(a), r * math.sin(a), 0.0])
        # A changed work-surface height is not known: plan for the nominal height, hover higher by
        # the margin, descend slowly through it and take the height from the first touch.
        self.height_unknown = "perturb.height" in t.applied_randomization
        if self.height_unknown:
            self.estimate = Pose(self.estimate.p - [0.0, 0.0, t.height_delta_m], self.estimate.q)
        self._seen_target = np.array(frame.p, float)
        self.replans = 0
        self.stage = "above"
        self.theta = 0.0
        self.contact_z = None
        self.steps_in_stage = 0

    @property
    def height_margin_m(self) -> float:
        return self.height_margin_when_unknown_m if self.height_unknown else 0.0

    def _watch_target(self) -> bool:
        """Re-read the target pose (privileged, as a person watching it): if it jumped, move the
        estimate with it and back off to re-approach. True when it did."""
        now = np.array(self.task.target_frame().p, float)
        d = now - self._seen_target
        if float(np.linalg.norm(d[:2])) < self.jump_detect_m:
            return False
        self._seen_target = now
        self.estimate = Pose(self.estimate.p + [d[0], d[1], 0.0], self.estimate.q)
        self.theta = 0.0
        self.replans += 1
        self._go("retreat")
        return True

    def _tcp_for_part(self, part_target: Pose) -> Pose:
        """The tcp pose that puts the part's asset frame at ``part_target`` (grasp read live)."""
        robot, t = self.task.robot, self.task
        in_hand = robot.tcp_pose().inv() * t.part_pose()
        return part_target * in_hand.inv()

    def _part_goal(self, offset_in_estimate) -> Pose:
        # Keep the part upright in the target frame, its current yaw about the axis unchanged.
        t = self.task
        est = self.estimate
        cur = est.inv() * t.part_pose()
        if t.yaw_symmetry_rad is not None:
            # Upright, yaw snapped to the nearest symmetric copy of the target's.
            yaw = cur.rotation.as_euler("zyx")[0]
            k = round(yaw / t.yaw_symmetry_rad)
            return est * Pose.from_rotation(offset_in_estimate, Rotation.from_euler("z", k * t.yaw_symmetry_rad))
        z = cur.rotation.apply([0, 0, 1])
        fix = Rotation.align_vectors([[0, 0, 1]], [z])[0]
        return est * Pose.from_rotation(offset_in_estimate, fix * cur.rotation)

    def _go(self, stage: str) -> None:
        self.stage, self.steps_in_stage = stage, 0

    def act(self, obs, info) -> np.ndarray:
        t, robot = self.task, self.task.robot
        self.steps_in_stage += 1
        k = robot.config.pos_stiffness_n_per_m
        rel = self.estimate.inv() * t.part_pose()
        if info.get("success"):
            return action_towards(robot, robot.target, -1.0)
        if self._watch_target():
            rel = self.estimate.inv() * t.part_pose()
        hover = self.hover_m + self.height_margin_m
        if self.stage == "retreat":
            # Straight up from where the part is, to the hover height, then re-approach.
            goal = self._tcp_for_part(self._part_goal([rel.p[0], rel.p[1], hover]))
            if rel.p[2] > hover - 2e-3 and self.steps_in_stage > 1:
                self._go("above")
            return action_towards(robot, goal, -1.0, max_speed=0.5)
        if self.stage == "above":
            goal = self._tcp_for_part(self._part_goal([0, 0, hover]))
            if np.linalg.norm(rel.p - [0, 0, hover]) < 1.5e-3 and self.steps_in_stage > 3:
                self._go("descend")
            return action_towards(robot, goal, -1.0, max_speed=1.0)
        if self.stage == "descend" and self.height_unknown:
            if info["ft_force_n"] > 1.0:
                # First touch: that is the surface (the mouth's height).
                self.estimate = Pose(self.estimate.p + [0.0, 0.0, rel.p[2]], self.estimate.q)
                self.height_unknown = False
                self.contact_z = 0.0
                self._go("spiral")
                return action_towards(robot, robot.target, -1.0)
            speed = 0.25 if rel.p[2] > self.height_margin_when_unknown_m + 0.004 else 0.12
            goal = self._tcp_for_part(self._part_goal([0, 0, rel.p[2] - 0.004]))
            return action_towards(robot, goal, -1.0, max_speed=speed)
        if self.stage == "descend":
            if info["ft_force_n"] > 1.0 or rel.p[2] < -self.drop_mm / 1000.0:
                self.contact_z = float(rel.p[2])
                self._go("insert" if rel.p[2] < -self.drop_mm / 1000.0 else "spiral")
            speed = 0.25 if rel.p[2] > 0.004 else 0.08
            goal = self._tcp_for_part(self._part_goal([0, 0, rel.p[2] - 0.004]))
            return action_towards(robot, goal, -1.0, max_speed=speed)
        if self.stage == "spiral":
            if rel.p[2] < self.contact_z - self.drop_mm / 1000.0:
                self._go("insert")
            else:
                # Archimedean spiral r = b * theta; advance a fixed arc length per step.
                b = self.spiral_pitch_mm / 1000.0 / (2 * math.pi)
                r = b * self.theta
                self.theta += self.spiral_step_mm / 1000.0 / max(r, 0.5e-3)
                if b * self.theta > (t.estimate_error_mm + 1.5) / 1000.0:
                    self.theta = 0.0
                r = b * self.theta
                xy = [r * math.cos(self.theta), r * math.sin(self.theta)]
                goal = self._tcp_for_part(self._part_goal([xy[0], xy[1], self.contact_z]))
                goal = Pose(goal.p - [0, 0, self.press_n / k], goal.q)
                return action_towards(robot, goal, -1.0, max_speed=1.0)
        # insert: push down with a bounded force, laterally compliant (the target follows the part). The goal
        # sits insert_press_n / stiffness below where the part is now (not at the hole's bottom): a part that
        # slides goes home as fast as before, one that sticks is pushed with that force and no more. A goal
        # at the bottom asked for (depth left) x stiffness, up to 30 N, in a jam; a policy that took a
        # spiral state for an insert state imitated that push, and the peg slid up in the grasp (issue 30).
        z = max(rel.p[2] - self.insert_press_n / k, -t.depth_m - 0.002)
        goal = self._tcp_for_part(self._part_goal([rel.p[0], rel.p[1], z]))
        return action_towards(robot, goal, -1.0, max_speed=0.15)
