"""Plate wiping: press a held sponge pad on a plate and wipe a marked region, within a force band.

The marks are task state, not contact geometry: a grid of square patches on the plate's flat well.
A patch is wiped when, at one of the sampling substeps, its centre lies under the pad's wiping face
(shrunk by a margin), the face is within 1.5 mm of the surface, and the pad-plate normal force is
inside the wiping band. Hovering (too light) and scrubbing (too hard) wipe nothing; pressing harder
than the force limit at any time fails the episode. When the world renders, each patch is a thin
box in SAPIEN (render only, no physics) whose colour turns from sauce brown to the plate's white when
it is wiped, so the cameras see the progress.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from tasks.base import (DOWN, Expert, Task, action_towards, asset_pose, grasp_in_hand, load_asset,
                        register_task, set_asset_pose)
from tacsim.transforms import Pose

MARK_RGBA = (0.45, 0.22, 0.08, 1.0)
WIPED_RGBA = (0.93, 0.93, 0.90, 1.0)


@register_task("tacsim/PlateWiping-v0", max_episode_steps=250)
class PlateWiping(Task):
    """**Task description**: the robot holds a sponge-pad wiping tool (pad 70 x 45 mm, 60 g) by its
    knob between the GelSight gel and the opposite finger, above a fixed dinner plate (flat well of
    150 mm diameter). A rectangular region of the well (100 x 70 mm, 10 x 7 patches of 10 mm) is
    marked. Press the pad on the plate and wipe the whole region: a patch is removed only where the
    pad presses with a normal force between 2 and 15 N; never press harder than 25 N.

    **Randomizations**:
      - plate position: x in [0.46, 0.54] m, y in [-0.04, 0.04] m (round: its yaw does not matter);
      - marked region: centre offset +-5 mm in x and y from the plate centre;
      - grasp: knob offset along the jaw +-2 mm, pad face 49-51 mm below the tcp, tilt about the
        closing axis +-3 deg (the knob is round: the tool hangs from it);
      - start: pad face 40-70 mm above the well, +-30 mm laterally from the region centre.

    **Success conditions**:
      - aligned (A): the pad is on the well (face within 1.5 mm of it, tilt < 5 deg) and pressing
        within the wiping band (2-15 N) now;
      - success (I): at least 95 % of the patches wiped and the pad-plate force never above 25 N.
    """

    eval_max_steps = 160  # 2 x the expert's p95 76 steps over seeds 1000-1049 (tasks.base.Task)
    scene_objects = ("plate", "wiping_tool")

    instruction = "wipe the marked area of the plate"
    band_n = (2.0, 15.0)
    force_limit_n = 25.0
    coverage_goal = 0.95
    patch_pitch_m = 0.010
    grid = (10, 7)               # patches along x, y
    face_margin_m = 0.003        # a patch counts as under the pad this far inside the face outline
    contact_gap_m = 1.5e-3
    wipe_every_substeps = 4      # mark sampling at 120 Hz with the default 480 Hz physics
    perturbations = ("grasp", "height")
    # The knob is a 30 mm ball: off-centre more than a few mm along the jaw it rolls out.
    grasp_limits = (3.0, 2.0, 10.0)
    surface_parts = (("plate_body", "plate_asset", "plate_pose"),)
    nominal_episode_steps = 50       # the expert's typical episode (physics only); no target jump here

    def load_scene(self, world, robot) -> None:
        import assets
        self.plate_asset = assets.build_asset("plate")
        self.tool_asset = assets.build_asset("wiping_tool")
        pf, tf = self.plate_asset.facts, self.tool_asset.facts
        self.surface_z = pf["wipe_surface_z_mm"] / 1000.0
        self.well_radius = pf["wipe_surface_radius_mm"] / 1000.0
        self.face_half = np.asarray(tf["wipe_face_size_mm"], float) / 2000.0
        self.grasp_z = tf["grasp_point_mm"][2] / 1000.0
        self.plate_body = load_asset(world, self.plate_asset, self.scene_objects[0], Pose([0.5, 0, 0]), fixed=True)
        self.tool_body = load_asset(world, self.tool_asset, self.scene_objects[1], Pose([0.3, 0.3, 0.2]))
        world.pb.changeDynamics(self.plate_body.uid, -1, lateralFriction=0.4)
        world.pb.changeDynamics(self.tool_body.uid, -1, lateralFriction=0.6, spinningFriction=0.05)
        nx, ny = self.grid
        gx = (np.arange(nx) - (nx - 1) / 2) * self.patch_pitch_m
        gy = (np.arange(ny) - (ny - 1) / 2) * self.patch_pitch_m
        self.patch_local = np.array([(x, y) for y in gy for x in gx])    # in the region frame
        self.plate_pose = Pose([0.5, 0, 0])
        self.region_center = np.array([0.5, 0.0])
        self.wiped = np.zeros(len(self.patch_local), bool)
        self.force_n = 0.0
        self.max_force_n = 0.0
        self._substep_i = 0
        self._patch_shapes = []
        self._patch_entity = None
        if world.scene is not None:
            self._add_mark_visuals(world)

    def _add_mark_visuals(self, world) -> None:
        import sapien
        comp = sapien.render.RenderBodyComponent()
        h = self.patch_pitch_m * 0.45
        for x, y in self.patch_local:
            mat = sapien.render.RenderMaterial(base_color=list(MARK_RGBA), roughness=0.8, metallic=0.0)
            shape = sapien.render.RenderShapeBox([h, h, 0.0002], mat)
            shape.local_pose = sapien.Pose([float(x), float(y), 0.0])
            comp.attach(shape)
            self._patch_shapes.append(shape)
        entity = sapien.Entity()
        entity.name = "plate_marks"
        entity.add_component(comp)
        world.scene.add_entity(entity)
        self._patch_entity = entity

    def _update_mark_visuals(self) -> None:
        if not self._patch_shapes:
            return
        import sapien
        z = self.plate_pose.p[2] + self.surface_z + 0.0003
        self._patch_entity.set_pose(sapien.Pose([float(self.region_center[0]), float(self.region_center[1]), z]))
        for shape, w in zip(self._patch_shapes, self.wiped):
            shape.material.set_base_color(list(WIPED_RGBA if w else MARK_RGBA))

    # -- episode -------------------------------------------------------------------------------
    def initialize_episode(self, rng, options) -> None:
        self.plate_pose = Pose([self.placement(rng, 0.46, 0.54), self.placement(rng, -0.04, 0.04), 0.0])
        set_asset_pose(self.world, self.plate_body, self.plate_asset, self.plate_pose)
        self.region_center = self.plate_pose.p[:2] + self.placement(rng, -0.005, 0.005, 2)
        self.wiped[:] = False
        self.force_n = self.max_force_n = 0.0
        self._substep_i = 0
        obj_in_tcp = self.sample_grasp(rng, (2.0, 0.0), 3.0, (self.grasp_z - 0.001, self.grasp_z + 0.001))
        dz = self.grasp_offsets[1]
        surface = self.plate_pose.p[2] + self.surface_z
        start = Pose.from_rotation([*(self.region_center + self.placement(rng, -0.03, 0.03, 2)),
                                    surface + dz + self.placement(rng, 0.04, 0.07)], DOWN)
        grasp_in_hand(self, self.tool_body, self.tool_asset, obj_in_tcp, start, 0.030)
        # Settling in the hand must not count as wiping.
        self.wiped[:] = False
        self.force_n = self.max_force_n = 0.0
        self._update_mark_visuals()

    def on_surface_moved(self, d) -> None:
        self.region_center = self.region_center + np.asarray(d[:2])
        self._update_mark_visuals()

    # -- marks ---------------------------------------------------------------------------------
    def tool_pose(self) -> Pose:
        return asset_pose(self.world, self.tool_body, self.tool_asset)

    def plate_force_n(self) -> float:
        cps = self.world.pb.getContactPoints(bodyA=self.tool_body.uid, bodyB=self.plate_body.uid)
        return float(sum(c[9] for c in cps))

    def patches_world(self) -> np.ndarray:
        return self.patch_local + self.region_center

    def _face_state(self) -> tuple[float, float]:
        """(gap of the face above the well (m), tilt of the tool from upright (deg))."""
        tp = self.tool_pose()
        gap = float(tp.p[2] - (self.plate_pose.p[2] + self.surface_z))
        z = tp.rotation.apply([0.0, 0.0, 1.0])
        return gap, math.degrees(math.acos(float(np.clip(z[2], -1.0, 1.0))))

    def _under_face(self) -> np.ndarray:
        tp = self.tool_pose()
        pts = self.patches_world()
        rel = tp.rotation.inv().apply(np.c_[pts - tp.p[:2], np.zeros(len(pts))])
        lim = self.face_half - self.face_margin_m
        return (np.abs(rel[:, 0]) < lim[0]) & (np.abs(rel[:, 1]) < lim[1])

    def substep(self) -> None:
        self._substep_i += 1
        if self._substep_i % self.wipe_every_substeps:
            return
        f = self.plate_force_n()
        self.force_n = f
        self.max_force_n = max(self.max_force_n, f)
        if self.band_n[0] <= f <= self.band_n[1]:
            gap, tilt = self._face_state()
            if gap < self.contact_gap_m and tilt < 5.0:
                self.wiped |= self._under_face()

    def after_control_step(self) -> None:
        self._update_mark_visuals()

    def coverage(self) -> float:
        return float(self.wiped.mean())

    def evaluate(self) -> dict:
        gap, tilt = self._face_state()
        on_plate = gap < self.contact_gap_m and tilt < 5.0 and self.force_n > 0.0
        in_band = self.band_n[0] <= self.force_n <= self.band_n[1]
        aligned = bool(on_plate and in_band)
        over = self.max_force_n > self.force_limit_n
        cov = self.coverage()
        success = bool(cov >= self.coverage_goal and not over)
        if success:
            phase = "success"
        elif aligned:
            phase = "interaction"
        elif self.force_n > 0.0:
            phase = "alignment"
        elif gap < 0.03:
            phase = "pre-contact"
        else:
            phase = "approach"
        return {"phase": phase, "aligned": aligned, "success": success, "coverage": cov,
                "patches_left": int((~self.wiped).sum()), "force_limit_exceeded": bool(over),
                "max_force_n": float(self.max_force_n), "face_gap_mm": gap * 1000.0, "tool_tilt_deg": tilt}

    @property
    def held_body(self):
        return self.tool_body

    def contact_readings(self) -> dict:
        return {"ft_force_n": float(self.force_n)}

    def camera_targets(self) -> dict[str, tuple]:
        return {"base": ((1.0, 0.0, 0.45), (0.5, 0.0, 0.0)), "side": ((0.5, -0.5, 0.4), (0.5, 0.0, 0.0))}

    # -- constructed states --------------------------------------------------------------------
    def constructed_states(self) -> list[dict]:
        n = len(self.wiped)
        return [dict(name="above the plate", gap=0.03, force=0.0, wiped=0, over=False, aligned=False, success=False),
                dict(name="hovering on the surface", gap=0.0, force=0.5, wiped=0, over=False, aligned=False,
                     success=False),
                dict(name="pressing in the band", gap=0.0, force=6.0, wiped=n // 2, over=False, aligned=True,
                     success=False),
                dict(name="pressing too hard", gap=0.0, force=20.0, wiped=n // 2, over=False, aligned=False,
                     success=False),
                dict(name="all wiped", gap=0.0, force=6.0, wiped=n, over=False, aligned=True, success=True),
                dict(name="all wiped, force limit exceeded", gap=0.0, force=6.0, wiped=n, over=True, aligned=True,
                     success=False)]

    def apply_constructed_state(self, case: dict) -> None:
        """Place the tool on (or above) the region and set the mark state and the force reading."""
        c = self.region_center
        set_asset_pose(self.world, self.tool_body, self.tool_asset,
                       Pose([c[0], c[1], self.plate_pose.p[2] + self.surface_z + case["gap"]]))
        self.wiped[:] = False
        self.wiped[:case["wiped"]] = True
        self.force_n = float(case["force"])
        self.max_force_n = self.force_limit_n + 1.0 if case["over"] else self.force_n

    def make_expert(self, rng):
        return WipeExpert(self, rng)


@dataclass
class WipeExpert(Expert):
    """Lower the pad to touch (the pad-plate force), then follow a boustrophedon path over the
    region while an integral loop on the measured force keeps it at ``press_n`` (mid-band); if
    patches remain after a pass, visit them one by one."""

    press_n: float = 7.0
    speed_m: float = 0.006          # path advance per control step
    force_gain_m_per_n: float = 0.0004
    hover_m: float = 0.015
    height_margin_m: float = 0.025
    waypoints: list = field(default_factory=list)

    def __post_init__(self) -> None:
        t = self.task
        # Strokes along y (the stroke pushes the knob across the jaw, the stiff direction of the
        # grip), two columns 30 mm apart: the 70 mm pad's long side sweeps 100 mm in x.
        hx, hy = t.face_half - t.face_margin_m
        x0, x1 = t.patch_local[:, 0].min(), t.patch_local[:, 0].max()
        y0, y1 = t.patch_local[:, 1].min(), t.patch_local[:, 1].max()
        n_cols = max(1, math.ceil((x1 - x0 + 0.004) / (2 * hx - 0.006)))
        xs = np.linspace(x0 + hx - 0.005, x1 - hx + 0.005, n_cols) if n_cols > 1 else [0.5 * (x0 + x1)]
        ya, yb = y0 + hy - 0.006, y1 - hy + 0.006
        pts = []
        for i, x in enumerate(xs):
            ys = (ya, yb) if i % 2 == 0 else (yb, ya)
            pts += [(x, ys[0]), (x, ys[1])]
        self.waypoints = [np.asarray(p) + t.region_center for p in pts]
        self.n_path = len(self.waypoints)
        self.wp = 0
        self.stage = "above"
        self.steps_in_stage = 0
        self.z_offset = 0.0        # target below the surface contact height (m), integrated from force
        self.pos = np.asarray(self.waypoints[0], float)
        # The plate's height: nominal unless it was changed (then unknown: hover higher by a margin,
        # descend slowly through it, take the height from the first touch).
        self.height_unknown = "perturb.height" in t.applied_randomization
        self.surface = float(t.plate_pose.p[2] - t.height_delta_m + t.surface_z)

    def _go(self, stage: str) -> None:
        self.stage, self.steps_in_stage = stage, 0

    def _tcp_for_face(self, xy, z) -> Pose:
        t, robot = self.task, self.task.robot
        in_hand = robot.tcp_pose().inv() * t.tool_pose()
        face_goal = Pose([xy[0], xy[1], z])
        # Keep the hand's orientation (pointing down); only the face position is commanded.
        tcp_rot = robot.target.rotation
        return Pose.from_rotation(face_goal.p - tcp_rot.apply(in_hand.p), tcp_rot)

    def act(self, obs, info) -> np.ndarray:
        t, robot = self.task, self.task.robot
        self.steps_in_stage += 1
        if info.get("success"):
            return action_towards(robot, robot.target, -1.0)
        surface = self.surface
        face = t.tool_pose().p
        f = float(info["ft_force_n"])
        margin = self.height_margin_m if self.height_unknown else 0.0
        if self.stage == "above":
            goal = self._tcp_for_face(self.pos, surface + self.hover_m + margin)
            if np.linalg.norm(face[:2] - self.pos) < 2e-3 and abs(face[2] - surface - self.hover_m - margin) < 3e-3 \
                    and self.steps_in_stage > 3:
                self._go("descend")
            return action_towards(robot, goal, -1.0, max_speed=1.0)
        if self.stage == "descend":
            if f > 1.0:
                self.z_offset = 0.0
                if self.height_unknown:
                    # First touch: the face is on the well.
                    self.surface = surface = float(face[2])
                    self.height_unknown = False
                self._go("wipe")
            else:
                speed = 0.25 if face[2] - surface > 0.006 + margin else 0.08
                return action_towards(robot, self._tcp_for_face(self.pos, face[2] - 0.004), -1.0, max_speed=speed)
        # wipe: advance along the path, regulate the force by moving the target height.
        self.z_offset += self.force_gain_m_per_n * (self.press_n - f)
        self.z_offset = float(np.clip(self.z_offset, -0.004, 0.012))
        goal_xy = self.waypoints[self.wp]
        d = goal_xy - self.pos
        n = float(np.linalg.norm(d))
        if n < 1e-4:
            self._next_waypoint()
        else:
            self.pos = self.pos + d * min(1.0, self.speed_m / n)
        # Target height: the face on the surface, pushed down by the force set point (stiffness)
        # plus the integrated correction.
        k = robot.config.pos_stiffness_n_per_m
        z = surface - self.press_n / k - self.z_offset
        return action_towards(robot, self._tcp_for_face(self.pos, z), -1.0, max_speed=1.0)

    def _next_waypoint(self) -> None:
        t = self.task
        if self.wp + 1 < len(self.waypoints):
            self.wp += 1
            return
        # Path done: go to the remaining patches (nearest first), keeping the pad pressed.
        left = t.patches_world()[~t.wiped]
        if len(left):
            i = int(np.argmin(np.linalg.norm(left - self.pos, axis=1)))
            # Keep the pad inside the path's box (off the rim); the face margin still covers the patch.
            box = np.array(self.waypoints[:self.n_path])
            self.waypoints.append(np.clip(left[i], box.min(0), box.max(0)))
            self.wp += 1
