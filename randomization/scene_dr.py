"""Apply visual and physical domain randomization to a live env through the World's public API.

A SceneRandomizer records the nominal scene once (colours, light, camera poses, dynamics) and each
episode sets the randomized values relative to it, or restores the nominal ones when a group is
off, so episodes never accumulate changes. `apply` returns the names of what it changed: that list
is stored with the episode, so a dataset says what was randomized, not only what was drawn.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from tacsim.transforms import Pose

TABLE = "table"


def _rotate(v, axis, deg) -> np.ndarray:
    return Rotation.from_rotvec(np.asarray(axis) / np.linalg.norm(axis) * np.radians(deg)).apply(v)


class SceneRandomizer:
    """Visual and physical randomization for a TacsimEnv-like object (world, robot, cameras)."""

    def __init__(self, env):
        self.env = env
        w = env.world
        robot_uid = env.robot.body.uid
        self.bodies = [b for b in w.bodies.values() if b.uid != robot_uid]
        self.colors = {b.name: w.colors(b) for b in self.bodies}
        self.dynamics = {}
        for b in self.bodies:
            for link in b.links:
                info = w.pb.getDynamicsInfo(b.uid, link)
                self.dynamics[(b.uid, link)] = {"mass": info[0], "lateralFriction": info[1]}
        self.cameras = {}
        for name, cam in env.cameras.items():
            self.cameras[name] = cam.mount[2] if cam.mount is not None else Pose(cam.entity.pose.p, cam.entity.pose.q)
        self.ambient = tuple(w.config.ambient_light)

    def apply(self, values: dict) -> list[str]:
        applied = []
        applied += self._visual(values.get("visual"))
        applied += self._physics(values.get("physics"))
        return applied

    def _visual(self, v) -> list[str]:
        w = self.env.world
        if w.scene is None:
            return []
        if not v:
            w.set_key_light(w.NOMINAL_KEY_DIRECTION, w.NOMINAL_KEY_COLOR)
            w.scene.set_ambient_light(list(self.ambient))
            for b in self.bodies:
                self._set_colors(b, self.colors[b.name])
            self._set_cameras(None)
            return []
        d = _rotate(np.asarray(w.NOMINAL_KEY_DIRECTION, float), np.cross(w.NOMINAL_KEY_DIRECTION, v["light_axis"]) + 1e-9,
                    v["light_direction_jitter_deg"])
        w.set_key_light(d, np.asarray(w.NOMINAL_KEY_COLOR) * v["light_intensity_scale"] * np.asarray(v["light_color_scale"]))
        # There is no backdrop body: the background colour draw tints the ambient light.
        w.scene.set_ambient_light(list(np.clip(np.asarray(self.ambient) + 0.5 * np.asarray(v["background_color_offset"]), 0, 1)))
        for b in self.bodies:
            off = np.asarray(v["table_color_offset"] if b.name == TABLE else v["object_color_offset"])
            self._set_colors(b, [list(np.clip(np.asarray(c[:3]) + off, 0, 1)) + [c[3]] for c in self.colors[b.name]])
        self._set_cameras(v)
        return ["visual.light", "visual.ambient", "visual.colors", "visual.cameras"]

    def _set_colors(self, body, colors) -> None:
        import sapien
        i = 0
        for entity in body.render_entities.values():
            comp = entity.find_component_by_type(sapien.render.RenderBodyComponent)
            for shape in comp.render_shapes:
                for part in shape.parts:
                    if i < len(colors):
                        part.material.base_color = list(colors[i])
                    i += 1

    def _set_cameras(self, v) -> None:
        for name, cam in self.env.cameras.items():
            nominal = self.cameras[name]
            if v is None:
                pose = nominal
            else:
                shift = np.asarray(v["camera_shift_axis"]) * v["camera_position_jitter_mm"] / 1000.0
                rot = Rotation.from_rotvec(np.asarray(v["camera_rotation_axis"]) * np.radians(v["camera_rotation_jitter_deg"]))
                pose = Pose.from_rotation(nominal.p + shift, rot * nominal.rotation)
            if cam.mount is not None:
                cam.mount = (cam.mount[0], cam.mount[1], pose)
            else:
                cam.set_pose(pose)
        self.env.world.sync_render()

    def _physics(self, v) -> list[str]:
        pb = self.env.world.pb
        for (uid, link), nominal in self.dynamics.items():
            if not v:
                pb.changeDynamics(uid, link, lateralFriction=nominal["lateralFriction"])
                if nominal["mass"] > 0:
                    pb.changeDynamics(uid, link, mass=nominal["mass"], linearDamping=0.04, angularDamping=0.04)
                continue
            pb.changeDynamics(uid, link, lateralFriction=nominal["lateralFriction"] * v["friction_scale"])
            if nominal["mass"] > 0:
                pb.changeDynamics(uid, link, mass=nominal["mass"] * v["mass_scale"],
                                  linearDamping=0.04 * v["damping_scale"], angularDamping=0.04 * v["damping_scale"])
        # Clearance is geometry: the task applies it at reset from options (tasks.clearance) and
        # lists "physics.clearance" in its own applied list when it can.
        return ["physics.friction", "physics.mass", "physics.damping"] if v else []
