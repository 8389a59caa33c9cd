"""Peg-in-hole: insert a held round peg into a blind hole with sub-millimetre clearance."""

from __future__ import annotations

import math

from scipy.spatial.transform import Rotation

from tasks.base import DOWN, grasp_in_hand, load_asset, register_task, set_asset_pose
from tasks.clearance import ClearanceVariants, requested_clearance_mm
from tasks.insertion import InsertionTask
from tacsim.transforms import Pose


@register_task("tacsim/PegInHole-v0", max_episode_steps=200)
class PegInHole(InsertionTask):
    """**Task description**: the robot holds a round peg (12 mm diameter, 50 mm long, 25 g) between
    the GelSight gel and the opposite finger, above a fixed board with a blind round hole (20 mm
    deep, 0.4 mm radial clearance, no chamfer). Insert the peg to the bottom of the hole.

    **Randomizations**:
      - board position on the table: x in [0.47, 0.53] m, y in [-0.04, 0.04] m; yaw in [-20, 20] deg;
      - hole clearance: 0.2-0.5 mm in 0.05 mm levels, when a draw asks (``physics.clearance_mm``)
        and the env is built with ``clearance_levels=True`` (``tasks.clearance``);
      - grasp: peg offset along the jaw +-3 mm, peg bottom 38-42 mm below the tcp, tilt about the
        closing axis +-3 deg;
      - start: tcp 80-110 mm above the board top, +-40 mm laterally from the hole, yaw +-10 deg.

    **Success conditions**:
      - aligned (A): the peg's bottom centre is inside the hole (more than 1 mm below the mouth,
        less than 2 mm off the axis, tilt < 10 deg);
      - success (I): aligned and inserted to at least 90 % of the hole depth (18 mm).
    """

    eval_max_steps = 230  # 2 x the expert's p95 114 steps over seeds 1000-1049 (tasks.base.Task)
    scene_objects = ("hole_board", "peg")

    instruction = "insert the peg into the hole"
    clearance_mm = 0.4
    depth_m = 0.020
    perturbations = ("grasp", "target", "height")
    surface_parts = (("target_body", "board_asset", "board_pose"),)
    nominal_episode_steps = 85      # the expert's median episode, physics only (seeds 0-5: 64-108)

    supports_clearance = True

    def __init__(self, clearance_levels: bool = False, **kw):
        super().__init__(**kw)
        self.clearance_levels = bool(clearance_levels)

    def load_scene(self, world, robot) -> None:
        import assets
        self.params = assets.PegParams(peg_length_mm=50.0)
        self.board_asset = assets.build_asset("hole_board", self.params)
        self.part_asset = assets.build_asset("peg_round", self.params)
        f = self.board_asset.facts
        self.hole_in_board = Pose([f["round_hole_center_mm"][0] / 1000.0, f["round_hole_center_mm"][1] / 1000.0,
                                   f["top_z_mm"] / 1000.0])
        self.target_body = load_asset(world, self.board_asset, self.scene_objects[0], Pose([0.5, 0, 0]), fixed=True)
        self.part_body = load_asset(world, self.part_asset, self.scene_objects[1], Pose([0.3, 0.3, 0.1]))
        for b in (self.target_body, self.part_body):
            world.pb.changeDynamics(b.uid, -1, lateralFriction=0.5)
        self.board_pose = Pose([0.5, 0, 0])
        self.boards = ClearanceVariants(world, (self.target_body, self.board_asset, self.clearance_mm), "hole_board",
                                     self.params, friction=0.5, enabled=self.clearance_levels)

    def target_frame(self) -> Pose:
        return self.board_pose * self.hole_in_board

    def initialize_episode(self, rng, options) -> None:
        want = requested_clearance_mm(options)
        self.target_body, self.board_asset, self.clearance_mm = self.boards.select(want)
        self.applied_clearance_mm = self.clearance_mm
        if want is not None:
            self.applied_randomization.append("physics.clearance")
        yaw = math.radians(self.placement(rng, -20, 20))
        self.board_pose = Pose.from_rotation([self.placement(rng, 0.47, 0.53), self.placement(rng, -0.04, 0.04), 0.0],
                                             Rotation.from_euler("z", yaw))
        set_asset_pose(self.world, self.target_body, self.board_asset, self.board_pose)
        hole = self.target_frame().p
        obj_in_tcp = self.sample_grasp(rng, (3.0, 0.0), 3.0, (0.038, 0.042))
        start = Pose.from_rotation(
            hole + [self.placement(rng, -0.04, 0.04), self.placement(rng, -0.04, 0.04), 0.0],
            Rotation.from_euler("z", math.radians(self.placement(rng, -10, 10))) * DOWN)
        # Height: the peg bottom 40-70 mm above the board top.
        start = Pose(start.p + [0, 0, obj_in_tcp.p[2] + self.placement(rng, 0.04, 0.07)], start.q)
        grasp_in_hand(self, self.part_body, self.part_asset, obj_in_tcp, start, 0.012)
