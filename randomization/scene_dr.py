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
                self.dynamics[(b.uid, link)] = {"mass": info[0], "lateralFriction": info[1], "inertia": list(info[2])}
        self._physics_changed = False  # the scene's dynamics are the loaded ones until a draw changes them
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

    def camera_pose(self, name: str, v) -> Pose:
        """Camera `name`'s pose under the visual draw `v` (None: nominal): a world pose, or for a mounted
        camera its pose on the link."""
        nominal = self.cameras[name]
        if not v:
            return nominal
        shift = np.asarray(v["camera_shift_axis"]) * v["camera_position_jitter_mm"] / 1000.0
        rot = Rotation.from_rotvec(np.asarray(v["camera_rotation_axis"]) * np.radians(v["camera_rotation_jitter_deg"]))
        return Pose.from_rotation(nominal.p + shift, rot * nominal.rotation)

    def _set_cameras(self, v) -> None:
        for name, cam in self.env.cameras.items():
            pose = self.camera_pose(name, v)
            if cam.mount is not None:
                cam.mount = (cam.mount[0], cam.mount[1], pose)
            else:
                cam.set_pose(pose)
        self.env.world.sync_render()

    def _physics(self, v) -> list[str]:
        """Scale friction, mass and damping from the nominal scene, or leave it exactly as loaded.

        With no physics drawn the dynamics are not touched at all (unless an earlier draw changed
        them, which is undone): a changeDynamics(mass=...) call makes PyBullet recompute the link's
        inertia from its collision shape, and setting the damping changes an episode's states even to
        the default value, so a "nominal" restore on every episode made the factory's physics differ
        from the env's (the lightbulb's yaw inertia went from 3.2e-6 to 9.6e-6 kg m^2 and its expert
        timed out). The mass is therefore always followed by the nominal inertia, scaled with it (same
        geometry), in a separate call (PyBullet 3.2.7 drops the inertia when it comes with other
        arguments, see tasks/lightbulb_screwing.py). PyBullet cannot report a link's damping; the
        randomized damping scales its default, 0.04, and undoing it sets that default back."""
        if not v and not self._physics_changed:
            return []
        pb = self.env.world.pb
        friction, mass, damping = (1.0, 1.0, 1.0) if not v else (v["friction_scale"], v["mass_scale"], v["damping_scale"])
        for (uid, link), nominal in self.dynamics.items():
            pb.changeDynamics(uid, link, lateralFriction=nominal["lateralFriction"] * friction)
            if nominal["mass"] > 0:
                pb.changeDynamics(uid, link, mass=nominal["mass"] * mass, linearDamping=0.04 * damping,
                                  angularDamping=0.04 * damping)
                pb.changeDynamics(uid, link, localInertiaDiagonal=[i * mass for i in nominal["inertia"]])
        self._physics_changed = bool(v)
        # Clearance is geometry: the task applies it at reset from options (tasks.clearance) and
        # lists "physics.clearance" in its own applied list when it can.
        return ["physics.friction", "physics.mass", "physics.damping"] if v else []
