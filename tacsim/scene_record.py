"""A scene record: what the cameras were shown, per frame, so the pictures can be rendered again.

PyBullet decides where everything is; SAPIEN only draws it. After `World.sync_render` every rendered
entity holds its pose (float32, SAPIEN's own storage), and a picture depends on those poses, the view
cameras' poses, the entities' visibility, the materials' colours and the lights. A `SceneRecorder`
captures the per-frame part of that state; `apply` puts it back into another World built from the same
scene, so `take_picture` gives the same pixels without stepping the physics (issue 32: a recorded corpus
re-rendered).

What a frame holds (`SceneLayout` names the order):

- the pose (x, y, z, qw, qx, qy, qz; world frame, float32 as SAPIEN stores it) of every entity that
  draws something (each body link's twin, markers, entities a task adds itself) and of every view camera;
- each drawing entity's visibility (a task parks its unused clearance copies invisible);
- the base colour of every material part of the entities no body owns (markers, a task's own entities:
  the plate-wiping marks turn colour as they are wiped).

Per episode, not per frame: the lights, the ambient light, the bodies' colours and the camera jitter,
which the factory sets from the episode's visual draw (`randomization.scene_dr.SceneRandomizer`); a
re-render sets them from the same draw, or from a new one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

POSE_WIDTH = 7  # x, y, z, qw, qx, qy, qz


class SceneRecordError(ValueError):
    """A scene record does not fit the World it is applied to (another task or scene)."""


@dataclass(frozen=True)
class SceneLayout:
    """The order of a frame's values.

    entities: names of the drawing entities (``body/link``, ``marker/name``, a task's own), then the view
        cameras (``camera/base``, ...), in capture order; a repeated name gets ``#k``.
    cameras: the view cameras' names (base, side, wrist), in the order of their entities at the end.
    colored: (entity name, number of material parts) of the entities whose colours are recorded.
    """

    entities: tuple[str, ...]
    cameras: tuple[str, ...]
    colored: tuple[tuple[str, int], ...]

    @property
    def drawing(self) -> int:
        """How many entities draw something (the first ones; the cameras follow)."""
        return len(self.entities) - len(self.cameras)

    @property
    def width(self) -> int:
        """float32 values a frame holds: poses, visibilities, colours."""
        return len(self.entities) * POSE_WIDTH + self.drawing + 4 * sum(n for _, n in self.colored)

    def to_dict(self) -> dict:
        return {"entities": list(self.entities), "cameras": list(self.cameras),
                "colored": [[k, n] for k, n in self.colored]}

    @classmethod
    def from_dict(cls, d: dict) -> "SceneLayout":
        return cls(tuple(d["entities"]), tuple(d["cameras"]), tuple((k, int(n)) for k, n in d["colored"]))


def _unique(names: list[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for n in names:
        k = seen.get(n, 0)
        seen[n] = k + 1
        out.append(n if k == 0 else f"{n}#{k}")
    return out


def _parts(entity) -> list:
    import sapien
    comp = entity.find_component_by_type(sapien.render.RenderBodyComponent)
    return [part for shape in comp.render_shapes for part in shape.parts]


class SceneRecorder:
    """Capture and apply the per-frame render state of a World's scene.

    Args:
        world: a rendering tacsim.world.World.
        cameras: the view cameras ({name: tacsim.camera.Camera}, e.g. ``TacsimEnv.cameras``); other
            cameras (the gel's depth camera) are not recorded: they make no view.
    """

    def __init__(self, world, cameras: dict):
        import sapien
        if world.scene is None:
            raise SceneRecordError("a scene record needs a rendering World (WorldConfig(render=True))")
        self.world = world
        cam_entities = {id(c.entity) for c in cameras.values()}
        owned = {id(e) for b in world.bodies.values() for e in b.render_entities.values()}
        drawing = [e for e in world.scene.entities
                   if id(e) not in cam_entities and e.find_component_by_type(sapien.render.RenderBodyComponent)]
        self._cam_names = tuple(sorted(cameras))
        self._entities = drawing + [cameras[k].entity for k in self._cam_names]
        self._components = [e.find_component_by_type(sapien.render.RenderBodyComponent) for e in drawing]
        names = _unique([e.name for e in self._entities])
        self._colored = [(i, _parts(e)) for i, e in enumerate(drawing) if id(e) not in owned]
        self.layout = SceneLayout(tuple(names), self._cam_names,
                                  tuple((names[i], len(p)) for i, p in self._colored))

    def capture(self) -> np.ndarray:
        """This frame's state: float32 (layout.width,) (poses, then visibilities, then colours)."""
        out = np.empty(self.layout.width, np.float32)
        poses = out[:len(self._entities) * POSE_WIDTH].reshape(-1, POSE_WIDTH)
        for row, e in zip(poses, self._entities):
            p = e.pose
            row[:3] = p.p
            row[3:] = p.q
        at = poses.size
        out[at:at + len(self._components)] = [c.visibility for c in self._components]
        at += len(self._components)
        for _, parts in self._colored:
            for part in parts:
                out[at:at + 4] = part.material.base_color
                at += 4
        return out

    def check(self, layout: SceneLayout) -> None:
        """Raise SceneRecordError unless a record of `layout` can be applied to this World."""
        if layout != self.layout:
            mine, theirs = set(self.layout.entities), set(layout.entities)
            what = (f"entities only in the record: {sorted(theirs - mine)[:6]}, only in this scene: "
                    f"{sorted(mine - theirs)[:6]}" if mine != theirs else "the same entities in another order, or "
                    "other cameras or material parts")
            raise SceneRecordError(f"the scene record does not fit this scene ({what}): re-render with the task "
                                   "and options that recorded it")

    def apply(self, state: np.ndarray, cameras: bool = True) -> None:
        """Put a captured state back (SAPIEN poses, visibilities, colours). `cameras` False leaves the view
        cameras where they are (a re-render that moves them itself)."""
        import sapien
        state = np.asarray(state, np.float32)
        n = len(self._entities) if cameras else len(self._components)
        poses = state[:len(self._entities) * POSE_WIDTH].reshape(-1, POSE_WIDTH)
        for row, e in zip(poses[:n], self._entities[:n]):
            e.set_pose(sapien.Pose(row[:3], row[3:]))
        at = poses.size
        for c, v in zip(self._components, state[at:at + len(self._components)]):
            if c.visibility != v:
                c.visibility = float(v)
        at += len(self._components)
        for _, parts in self._colored:
            for part in parts:
                rgba = state[at:at + 4]
                if not np.array_equal(part.material.base_color, rgba):
                    part.material.base_color = rgba.tolist()
                at += 4

    def camera_pose(self, state: np.ndarray, name: str):
        """A view camera's recorded pose (tacsim.transforms.Pose, float64 of the stored float32)."""
        from tacsim.transforms import Pose
        i = len(self._entities) - len(self._cam_names) + self._cam_names.index(name)
        row = np.asarray(state[i * POSE_WIDTH:(i + 1) * POSE_WIDTH], np.float64)
        return Pose(row[:3], row[3:])
