"""Plug insertion: push a held two-pin plug into a socket (0.3 mm radial pin clearance)."""

from __future__ import annotations

import math

from scipy.spatial.transform import Rotation

from tasks.base import DOWN, grasp_in_hand, load_asset, register_task, set_asset_pose
from tasks.clearance import ClearanceVariants, requested_clearance_mm
from tasks.insertion import InsertionTask
from tacsim.transforms import Pose


@register_task("tacsim/PlugInsertion-v0", max_episode_steps=300)
class PlugInsertion(InsertionTask):
    """**Task description**: the robot holds a two-pin (Europlug-like) plug by its body, pins down,
    between the GelSight gel and the opposite finger, above a fixed socket block. Insert both 4 mm
    pins into their holes (0.3 mm radial clearance, no chamfer) until the plug face sits on the
    socket face (19 mm). The pins are hidden from the wrist camera by the plug body.

    **Randomizations**:
      - socket position: x in [0.47, 0.53] m, y in [-0.04, 0.04] m; yaw in [-20, 20] deg;
      - pin clearance: 0.2-0.5 mm in 0.05 mm levels, when a draw asks (``physics.clearance_mm``)
        and the env is built with ``clearance_levels=True`` (``tasks.clearance``);
      - grasp: plug offset along the jaw +-3 mm, pin face 22-26 mm below the tcp, tilt about the
        closing axis +-3 deg;
      - start: pin tips 40-70 mm above the socket face, +-40 mm laterally, tcp yaw +-10 deg.

    **Success conditions**:
      - aligned (A): both pins have entered their holes (pin tips more than 1 mm below the face, the
        plug less than 2 mm off the socket axis and tilted < 10 deg);
      - success (I): aligned and inserted to at least 90 % of the pin length (17.1 mm).
    """

    eval_max_steps = 470  # 2 x the expert's p95 233 steps over seeds 1000-1049 (tasks.base.Task)
    scene_objects = ("plug_socket", "plug")

    instruction = "insert the plug into the socket"
    yaw_symmetry_rad = math.pi
    perturbations = ("grasp", "target", "height")
    surface_parts = (("target_body", "socket_asset", "socket_pose"),)
    nominal_episode_steps = 100

    supports_clearance = True

    def __init__(self, clearance_levels: bool = False, **kw):
        super().__init__(**kw)
        self.clearance_levels = bool(clearance_levels)

    def load_scene(self, world, robot) -> None:
        import assets
        self.params = assets.PlugParams()
        self.socket_asset = assets.build_asset("plug_socket", self.params)
        self.part_asset = assets.build_asset("plug", self.params)
        f = self.socket_asset.facts
        self.clearance_mm = float(self.params.clearance_mm)
        self.depth_m = self.params.pin_length_mm / 1000.0
        # Insertion frame at the socket face, raised by the pin length: the plug's asset frame (its
        # pin face) is there when the pin tips touch the face.
        self.mouth_in_socket = Pose([0.0, 0.0, (f["face_z_mm"] + self.params.pin_length_mm) / 1000.0])
        self.target_body = load_asset(world, self.socket_asset, self.scene_objects[0], Pose([0.5, 0, 0]), fixed=True)
        self.part_body = load_asset(world, self.part_asset, self.scene_objects[1], Pose([0.3, 0.3, 0.1]))
        for b in (self.target_body, self.part_body):
            world.pb.changeDynamics(b.uid, -1, lateralFriction=0.5)
        self.socket_pose = Pose([0.5, 0, 0])
        self.sockets = ClearanceVariants(world, (self.target_body, self.socket_asset, self.clearance_mm), "plug_socket",
                                     self.params, friction=0.5, enabled=self.clearance_levels)

    def target_frame(self) -> Pose:
        return self.socket_pose * self.mouth_in_socket

    def initialize_episode(self, rng, options) -> None:
        want = requested_clearance_mm(options)
        self.target_body, self.socket_asset, self.clearance_mm = self.sockets.select(want)
        self.applied_clearance_mm = self.clearance_mm
        if want is not None:
            self.applied_randomization.append("physics.clearance")
        yaw = math.radians(self.placement(rng, -20, 20))
        self.socket_pose = Pose.from_rotation([self.placement(rng, 0.47, 0.53), self.placement(rng, -0.04, 0.04), 0.0],
                                              Rotation.from_euler("z", yaw))
        set_asset_pose(self.world, self.target_body, self.socket_asset, self.socket_pose)
        mouth = self.target_frame().p
        obj_in_tcp = self.sample_grasp(rng, (3.0, 0.0), 3.0, (0.022, 0.026))
        start = Pose.from_rotation(
            mouth + [self.placement(rng, -0.04, 0.04), self.placement(rng, -0.04, 0.04), 0.0],
            Rotation.from_euler("z", math.radians(self.placement(rng, -10, 10))) * DOWN)
        start = Pose(start.p + [0, 0, obj_in_tcp.p[2] + self.placement(rng, 0.04, 0.07)], start.q)
        grasp_in_hand(self, self.part_body, self.part_asset, obj_in_tcp, start, self.params.body_thickness_mm / 1000.0)
