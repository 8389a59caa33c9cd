"""One world, two engines: PyBullet is the physics truth, SAPIEN a render-only mirror.

PyBullet (DIRECT) steps at a fixed rate with several substeps per control step; sleeping is off and
overlapping pairs are deterministic, so a seeded command sequence reproduces bit for bit. Every body
added through the World gets a SAPIEN twin built from PyBullet's own visual shape data, and after
each control step `sync_render` copies link poses across. Bodies are loaded once; resets move them
(PyBullet leaks memory when URDFs are reloaded).
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet as pb
from pybullet_utils.bullet_client import BulletClient

from tacsim.native_io import quiet_native_output
from tacsim.transforms import Pose


@dataclass(frozen=True)
class WorldConfig:
    physics_hz: float = 480.0
    control_hz: float = 20.0
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    solver_iterations: int = 50
    render: bool = True
    ambient_light: tuple[float, float, float] = (0.35, 0.35, 0.35)

    def __post_init__(self) -> None:
        if self.physics_hz <= 0 or self.control_hz <= 0:
            raise ValueError(f"physics_hz and control_hz must be positive, got {self.physics_hz}, {self.control_hz}")
        ratio = self.physics_hz / self.control_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(f"physics_hz ({self.physics_hz}) must be a whole multiple of control_hz ({self.control_hz})")

    @property
    def substeps(self) -> int:
        return int(round(self.physics_hz / self.control_hz))


@dataclass
class Body:
    """A PyBullet body and, when rendering, its SAPIEN twin (one render entity per link)."""

    uid: int
    name: str
    links: list[int] = field(default_factory=list)          # -1 for the base, then joint indices
    render_entities: dict[int, object] = field(default_factory=dict)
    # URDF base frame in the base's inertial frame (PyBullet reports the latter as the base pose).
    base_from_inertial: Pose = field(default_factory=Pose)


COLLISION_MARGIN_M = 1e-4

# A new SAPIEN RenderSystem costs ~8-15 s of lavapipe work before its first picture (its renderer
# set-up runs as shaders on the CPU), more than a whole short episode. A closed World therefore
# hands its (emptied) render system back, and the next World in the process reuses it. Every live
# World still has its own: one shared by two would let each world's cameras see the other's bodies.
_FREE_RENDER_SYSTEMS: list = []


def _take_render_system():
    import sapien
    return _FREE_RENDER_SYSTEMS.pop() if _FREE_RENDER_SYSTEMS else sapien.render.RenderSystem()


class World:
    """PyBullet physics plus a SAPIEN render mirror.

    Args:
        config: rates, gravity, solver settings and whether to build the SAPIEN scene at all.
    """

    def __init__(self, config: WorldConfig | None = None):
        self.config = config or WorldConfig()
        with quiet_native_output():  # PyBullet prints "argv[0]=" on connect
            self.pb = BulletClient(connection_mode=pb.DIRECT)
        self.pb.setPhysicsEngineParameter(
            fixedTimeStep=1.0 / self.config.physics_hz, numSubSteps=0,
            numSolverIterations=self.config.solver_iterations, deterministicOverlappingPairs=1)
        self.pb.setGravity(*self.config.gravity)
        self.bodies: dict[str, Body] = {}
        self.scene = None
        self._cameras: dict[str, object] = {}
        self.markers: dict[str, object] = {}  # render-only shapes (add_marker): SAPIEN entities, no body
        self.control_steps = 0
        if self.config.render:
            self._init_scene()

    # -- scene ---------------------------------------------------------------------------------
    def _init_scene(self) -> None:
        import sapien
        self._render_system = _take_render_system()
        self.scene = sapien.Scene([sapien.physx.PhysxCpuSystem(), self._render_system])
        self.scene.set_ambient_light(list(self.config.ambient_light))
        self.key_light = self.scene.add_directional_light(list(self.NOMINAL_KEY_DIRECTION),
                                                          list(self.NOMINAL_KEY_COLOR), shadow=False)
        self.scene.add_point_light([0.6, -0.6, 1.2], [0.6, 0.6, 0.6])

    NOMINAL_KEY_DIRECTION = (0.3, 0.4, -1.0)
    NOMINAL_KEY_COLOR = (0.9, 0.9, 0.9)

    def set_key_light(self, direction, color) -> None:
        """Direction (world, toward the scene) and RGB colour (intensity folded in) of the main light."""
        import sapien
        d = np.asarray(direction, np.float64)
        d = d / np.linalg.norm(d)
        # A directional light shines along its entity's +x axis.
        from tacsim.camera import look_at
        pose = look_at(np.zeros(3), d, up=(0.0, 0.0, 1.0) if abs(d[2]) < 0.99 else (1.0, 0.0, 0.0))
        self.key_light.set_entity_pose(sapien.Pose(pose.p, pose.q))
        self.key_light.set_color(list(np.clip(np.asarray(color, np.float64), 0.0, None)))

    def set_color(self, body: Body, rgba) -> None:
        """Render colour of every visual shape of a body (the physics is untouched)."""
        import sapien
        for entity in body.render_entities.values():
            comp = entity.find_component_by_type(sapien.render.RenderBodyComponent)
            for shape in comp.render_shapes:
                for part in shape.parts:
                    part.material.base_color = list(rgba)

    def colors(self, body: Body) -> list:
        """Base colours of a body's render shapes, in order (what set_color changes)."""
        import sapien
        out = []
        for entity in body.render_entities.values():
            comp = entity.find_component_by_type(sapien.render.RenderBodyComponent)
            for shape in comp.render_shapes:
                for part in shape.parts:
                    out.append(list(part.material.base_color))
        return out

    def close(self) -> None:
        if self.pb is not None:
            self.pb.disconnect()
            self.pb = None
        if self.scene is not None:
            # A picture still unread (an exception or Ctrl-C between taking and reading it) is read
            # first: removing entities under it crashes SAPIEN (Camera.finish_picture).
            for cam in self._cameras.values():
                cam.finish_picture()
            # Empty the render system (bodies, cameras, lights, anything a task added) and hand it
            # back for the next World of this process.
            for entity in list(self.scene.entities):
                entity.remove_from_scene()
            _FREE_RENDER_SYSTEMS.append(self._render_system)
            self._render_system = None
        self.scene = None

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- bodies --------------------------------------------------------------------------------
    def _register(self, uid: int, name: str, mirror: bool = True) -> Body:
        if name in self.bodies:
            raise ValueError(f"a body named {name!r} already exists; bodies are loaded once and moved on reset")
        links = [-1] + list(range(self.pb.getNumJoints(uid)))
        for link in links:
            # Sleeping would make results depend on history: keep every body awake. Mesh (convex hull)
            # shapes get a collision margin of millimetres *outside* the surface by default, so they
            # would touch (and the gel would feel them) before their rendered surface arrives: with
            # sub-millimetre clearances and a 0.06 mm/px sensor, keep the margin at 0.1 mm.
            self.pb.changeDynamics(uid, link, activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING,
                                   collisionMargin=COLLISION_MARGIN_M)
        info = self.pb.getDynamicsInfo(uid, -1)
        body = Body(uid=uid, name=name, links=links,
                    base_from_inertial=Pose.from_xyzw(info[3], info[4]).inv())
        if self.scene is not None and mirror:
            self._mirror(body)
        self.bodies[name] = body
        self.sync_render()
        return body

    def load_urdf(self, path: str | Path, name: str, pose: Pose = Pose(), fixed_base: bool = False,
                  scale: float = 1.0, flags: int = 0, mirror: bool = True) -> Body:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"URDF {path} not found")
        uid = self.pb.loadURDF(str(path), basePosition=pose.p.tolist(), baseOrientation=pose.q_xyzw.tolist(),
                               useFixedBase=fixed_base, globalScaling=scale,
                               flags=flags | pb.URDF_USE_INERTIA_FROM_FILE)
        return self._register(uid, name, mirror)

    def add_primitive(self, name: str, kind: str, size, mass: float = 0.0, pose: Pose = Pose(),
                      rgba=(0.7, 0.7, 0.7, 1.0), collision: bool = True, mirror: bool = True) -> Body:
        """A single-link body: kind 'box' (size = half extents), 'sphere' (radius), 'cylinder'
        (radius, length; axis z) or 'capsule' (radius, length)."""
        shape, kw_c, kw_v = _primitive_kwargs(kind, size)
        col = self.pb.createCollisionShape(shape, **kw_c) if collision else -1
        vis = self.pb.createVisualShape(shape, rgbaColor=list(rgba), **kw_v)
        uid = self.pb.createMultiBody(baseMass=mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                                      basePosition=pose.p.tolist(), baseOrientation=pose.q_xyzw.tolist())
        return self._register(uid, name, mirror)

    def add_marker(self, name: str, kind: str, size, pose: Pose = Pose(), rgba=(0.85, 0.08, 0.06, 1.0)) -> None:
        """A shape only the cameras see (e.g. the colour that marks a task's target): a SAPIEN entity and no
        PyBullet body, so the physics is exactly that of the world without it. (A collision-free PyBullet
        body is not enough: the gel gets a collision-filter entry with every body at each reset, and an
        entry moves PyBullet's numerics in the last digits, which contact-rich episodes amplify;
        ``tacsim.gelsight.sensor._normalize_filter_pairs``.) Sizes as ``add_primitive``; a no-op in a
        World without rendering. The gel's depth camera never draws markers (``render_only``)."""
        if name in self.markers:
            raise ValueError(f"a marker named {name!r} already exists; move it with set_marker_pose")
        if self.scene is None:
            return
        import sapien
        geom, _, kw = _primitive_kwargs(kind, size)
        dims = ([2 * v for v in kw["halfExtents"]] if kind == "box" else
                [kw["radius"]] if kind == "sphere" else [kw["length"], kw["radius"]])
        mat = sapien.render.RenderMaterial(base_color=list(rgba), roughness=0.6, metallic=0.0)
        comp = sapien.render.RenderBodyComponent()
        comp.attach(_render_shape(geom, dims, b"", mat))
        entity = sapien.Entity()
        entity.name = f"marker/{name}"
        entity.add_component(comp)
        self.scene.add_entity(entity)
        self.markers[name] = entity
        self.set_marker_pose(name, pose)

    def set_marker_pose(self, name: str, pose: Pose) -> None:
        """Move a marker (world pose); a no-op in a World without rendering."""
        if self.scene is None:
            return
        import sapien
        self.markers[name].set_pose(sapien.Pose(pose.p, pose.q))

    def add_mesh(self, name: str, visual_path: str | Path, collision_path: str | Path | None = None,
                 mass: float = 0.0, pose: Pose = Pose(), scale: float = 1.0, rgba=(0.7, 0.7, 0.7, 1.0),
                 mirror: bool = True) -> Body:
        """A body from mesh files (metres). PyBullet uses the convex hull of a dynamic mesh."""
        col_path = str(collision_path or visual_path)
        col = self.pb.createCollisionShape(pb.GEOM_MESH, fileName=col_path, meshScale=[scale] * 3)
        vis = self.pb.createVisualShape(pb.GEOM_MESH, fileName=str(visual_path), meshScale=[scale] * 3,
                                        rgbaColor=list(rgba))
        if col < 0 or vis < 0:
            raise ValueError(f"PyBullet could not load mesh {visual_path}")
        uid = self.pb.createMultiBody(baseMass=mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                                      basePosition=pose.p.tolist(), baseOrientation=pose.q_xyzw.tolist())
        return self._register(uid, name, mirror)

    def set_pose(self, body: Body, pose: Pose, zero_velocity: bool = True) -> None:
        self.pb.resetBasePositionAndOrientation(body.uid, pose.p.tolist(), pose.q_xyzw.tolist())
        if zero_velocity:
            self.pb.resetBaseVelocity(body.uid, [0, 0, 0], [0, 0, 0])

    def link_pose(self, body: Body, link: int = -1) -> Pose:
        """World pose of a link's URDF frame (-1: the base)."""
        if link == -1:
            # PyBullet reports the base's inertial frame; undo the URDF inertial offset.
            p, q = self.pb.getBasePositionAndOrientation(body.uid)
            return Pose.from_xyzw(p, q) * body.base_from_inertial
        else:
            s = self.pb.getLinkState(body.uid, link, computeForwardKinematics=True)
            p, q = s[4], s[5]
        return Pose.from_xyzw(p, q)

    # -- stepping ------------------------------------------------------------------------------
    def step(self, substeps: int | None = None) -> None:
        """Advance one control step (config.substeps physics steps), then mirror poses."""
        for _ in range(substeps or self.config.substeps):
            self.pb.stepSimulation()
        self.control_steps += 1
        self.sync_render()

    def sync_render(self) -> None:
        """Copy every link pose from PyBullet into SAPIEN (a no-op without rendering)."""
        if self.scene is None:
            return
        import sapien
        for body in self.bodies.values():
            ents = body.render_entities
            if not ents:
                continue
            # PyBullet's visual frames are relative to the URDF link frame (not the inertial one).
            if -1 in ents:
                pose = self.link_pose(body, -1)
                ents[-1].set_pose(sapien.Pose(pose.p, pose.q))
            links = [k for k in ents if k != -1]
            if links:
                # One batched query per body: per-link getLinkState calls and Pose objects were ~1 ms
                # a control step for the arm's 14 links (a cmp frame's budget is ~10 ms).
                for link, st in zip(links, self.pb.getLinkStates(body.uid, links, computeForwardKinematics=1)):
                    (x, y, z), (qx, qy, qz, qw) = st[4], st[5]
                    ents[link].set_pose(sapien.Pose([x, y, z], [qw, qx, qy, qz]))
        for cam in self._cameras.values():
            if cam.mount is not None:
                body, link, local = cam.mount
                cam.set_pose(self.link_pose(body, link) * local)

    def state_digest(self) -> bytes:
        """Bytes of every body's base and joint state: equal digests mean identical states."""
        parts = []
        for body in self.bodies.values():
            p, q = self.pb.getBasePositionAndOrientation(body.uid)
            v, w = self.pb.getBaseVelocity(body.uid)
            parts.append(np.array([*p, *q, *v, *w], np.float64))
            for j in range(self.pb.getNumJoints(body.uid)):
                pos, vel = self.pb.getJointState(body.uid, j)[:2]
                parts.append(np.array([pos, vel], np.float64))
        return b"".join(a.tobytes() for a in parts)

    # -- rendering -----------------------------------------------------------------------------
    def _mirror(self, body: Body) -> None:
        import sapien
        shapes_by_link: dict[int, list] = {}
        for vs in self.pb.getVisualShapeData(body.uid):
            link, geom, dims, fname, lpos, lorn, rgba = vs[1], vs[2], vs[3], vs[4], vs[5], vs[6], vs[7]
            rgba = list(rgba)
            if 0.0 < rgba[3] < 1.0:
                # Translucent surfaces are blended in an order that can differ between processes
                # (seen as up to 5 DN in the side view through the gel, breaking workers=1 ==
                # workers=2): render them opaque, so an episode gives the same pictures anywhere.
                rgba[3] = 1.0
            mat = sapien.render.RenderMaterial(base_color=rgba, roughness=0.6, metallic=0.0)
            local = sapien.Pose(lpos, [lorn[3], lorn[0], lorn[1], lorn[2]])
            shape = _render_shape(geom, dims, fname, mat)
            if shape is None:
                continue
            shape.local_pose = local * shape.local_pose
            shapes_by_link.setdefault(link, []).append(shape)
        for link, shapes in shapes_by_link.items():
            comp = sapien.render.RenderBodyComponent()
            for s in shapes:
                comp.attach(s)
            entity = sapien.Entity()
            entity.name = f"{body.name}/{link}"
            entity.add_component(comp)
            self.scene.add_entity(entity)
            body.render_entities[link] = entity

    def add_camera(self, config, pose: Pose | None = None, mount: tuple | None = None):
        """Add a camera (tacsim.camera.CameraConfig) at a world pose, or mounted on (body, link,
        local Pose) so it follows that link (link -1 is the base's inertial frame)."""
        from tacsim.camera import Camera
        if self.scene is None:
            raise RuntimeError("cameras need rendering: build the World with WorldConfig(render=True)")
        if config.name in self._cameras:
            raise ValueError(f"a camera named {config.name!r} already exists")
        cam = Camera(self.scene, config)
        if mount is not None:
            cam.mount = mount
        else:
            cam.set_pose(pose or Pose())
        self._cameras[config.name] = cam
        self.sync_render()
        return cam

    @property
    def cameras(self) -> dict:
        return dict(self._cameras)

    def set_visibility(self, body: Body, visible: bool) -> None:
        import sapien
        for entity in body.render_entities.values():
            entity.find_component_by_type(sapien.render.RenderBodyComponent).visibility = 1.0 if visible else 0.0

    @contextmanager
    def render_only(self, links):
        """Draw only the given (PyBullet uid, link) pairs of the World's bodies while the block runs
        (markers are hidden too; other entities that no body owns are untouched); visibilities are
        restored afterwards.

        A camera that can only see what touches it (the gel's depth camera) need not draw the whole
        arm: on lavapipe the Panda's ~100k visual triangles cost ~14 ms a picture, the few bodies
        in contact well under 1 ms. Read the picture inside the block."""
        import sapien
        keep = {(int(u), int(k)) for u, k in links}
        hidden = []
        for entity in self.markers.values():  # no body owns them, and nothing touches them
            comp = entity.find_component_by_type(sapien.render.RenderBodyComponent)
            if comp.visibility > 0.0:
                hidden.append((comp, comp.visibility))
                comp.visibility = 0.0
        for body in self.bodies.values():
            for link, entity in body.render_entities.items():
                if (body.uid, link) in keep:
                    continue
                comp = entity.find_component_by_type(sapien.render.RenderBodyComponent)
                if comp.visibility > 0.0:
                    hidden.append((comp, comp.visibility))
                    comp.visibility = 0.0
        try:
            yield
        finally:
            for comp, v in hidden:
                comp.visibility = v

    def update_render(self) -> None:
        if self.scene is None:
            raise RuntimeError("this World was built with render=False; pass WorldConfig(render=True)")
        self.scene.update_render()


def _primitive_kwargs(kind: str, size):
    s = np.atleast_1d(np.asarray(size, np.float64))
    if kind == "box":
        if s.shape != (3,) or (s <= 0).any():
            raise ValueError(f"box size must be 3 positive half extents (m), got {size!r}")
        return pb.GEOM_BOX, {"halfExtents": s.tolist()}, {"halfExtents": s.tolist()}
    if kind == "sphere":
        if s.shape != (1,) or s[0] <= 0:
            raise ValueError(f"sphere size must be a positive radius (m), got {size!r}")
        return pb.GEOM_SPHERE, {"radius": float(s[0])}, {"radius": float(s[0])}
    if kind in ("cylinder", "capsule"):
        if s.shape != (2,) or (s <= 0).any():
            raise ValueError(f"{kind} size must be (radius, length) in m, got {size!r}")
        g = pb.GEOM_CYLINDER if kind == "cylinder" else pb.GEOM_CAPSULE
        return g, {"radius": float(s[0]), "height": float(s[1])}, {"radius": float(s[0]), "length": float(s[1])}
    raise ValueError(f"unknown primitive {kind!r}; use box, sphere, cylinder or capsule")


def _render_shape(geom: int, dims, fname: bytes, mat):
    """A SAPIEN render shape equal to a PyBullet visual shape.

    Spheres, cylinders and capsules are tessellated finely here (not SAPIEN's coarse built-ins):
    the tactile depth camera resolves 0.06 mm, and coarse facets would show up as creases.
    """
    import sapien
    import trimesh
    rs = sapien.render
    if geom == pb.GEOM_BOX:
        return rs.RenderShapeBox(np.asarray(dims[:3]) / 2.0, mat)
    if geom == pb.GEOM_SPHERE:
        return _mesh_shape(trimesh.creation.icosphere(subdivisions=5, radius=float(dims[0])), mat)
    if geom == pb.GEOM_CYLINDER:  # dims = (length, radius), axis z in both engines here
        return _mesh_shape(trimesh.creation.cylinder(radius=float(dims[1]), height=float(dims[0]), sections=128), mat)
    if geom == pb.GEOM_CAPSULE:
        return _mesh_shape(trimesh.creation.capsule(height=float(dims[0]), radius=float(dims[1]), count=[64, 64]), mat)
    if geom == pb.GEOM_MESH:
        path = fname.decode() if isinstance(fname, bytes) else str(fname)
        if not path or not Path(path).is_file():
            return None
        return rs.RenderShapeTriangleMesh(path, list(dims[:3]), material=mat)
    return None


def _mesh_shape(mesh, mat):
    import sapien
    v = np.ascontiguousarray(mesh.vertices, np.float32)
    return sapien.render.RenderShapeTriangleMesh(
        v, np.ascontiguousarray(mesh.faces, np.uint32), np.ascontiguousarray(mesh.vertex_normals, np.float32),
        np.zeros((len(v), 2), np.float32), mat)
