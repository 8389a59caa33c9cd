"""`tacsim press`: press an indenter into a GelSight Mini in a real PyBullet + SAPIEN scene.

The gel is a static box whose top face is the sensing surface (world z = 0); its compliance is
PyBullet's contact stiffness, which the sensor moves at each read until the engine's normal force is
the elastic foundation's (docs/sensor.md, "Gel mechanics"). The indenter hangs on a fixed constraint
that is driven down until PyBullet reports the requested penetration, then moved sideways (shear)
and turned about the normal (twist). The depth camera behind the gel sees the penetration; the gel model
(`tacsim.gelsight.mechanics`) turns it into force, shear and twist, and the optics into an image.
"""

from __future__ import annotations

import json
import math
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from tacsim.gelsight.config import SensorConfig, resolve_sensor_config
from tacsim.gelsight.optics_numpy import TactileFrame
from tacsim.gelsight.sensor import GelSightSensor
from tacsim.transforms import Pose
from tacsim.world import World, WorldConfig

INDENTERS = ("sphere", "cylinder", "cube", "edge")


class IndenterError(ValueError):
    """The indenter name, file or mesh is unusable."""


@dataclass(frozen=True)
class PressConfig:
    """One press. `sensor`: a SensorConfig, a sensor YAML's path, or None (the default) for the shipped
    GelSight Mini (calibrated optics); resolved once here by `resolve_sensor_config`, so `cfg.sensor`
    is always a SensorConfig."""

    indenter: str = "sphere"          # one of INDENTERS, or a path to a mesh file
    depth_mm: float = 1.0
    shear_mm: tuple[float, float] = (0.0, 0.0)
    twist_deg: float = 0.0
    radius_mm: float = 4.0            # sphere/cylinder radius; half the cube's edge
    mesh_units: str = "mm"            # units of a mesh file: "mm" or "m"
    seed: int = 0
    sensor: SensorConfig | str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "sensor", resolve_sensor_config(self.sensor))
        if not (isinstance(self.depth_mm, (int, float)) and math.isfinite(self.depth_mm)):
            raise ValueError(f"--depth-mm must be a finite number, got {self.depth_mm!r}")
        if self.depth_mm < 0:
            raise ValueError(f"--depth-mm must be >= 0 (how far the indenter sinks into the gel), got {self.depth_mm}")
        if self.depth_mm >= self.sensor.gel.thickness_mm:
            raise ValueError(f"--depth-mm {self.depth_mm} reaches through the {self.sensor.gel.thickness_mm} mm gel; "
                             "use a smaller depth")
        if not all(math.isfinite(v) for v in (*self.shear_mm, self.twist_deg, self.radius_mm)):
            raise ValueError("--shear-mm, --twist-deg and --radius-mm must be finite numbers")
        if self.radius_mm <= 0:
            raise ValueError(f"--radius-mm must be positive, got {self.radius_mm}")
        if self.mesh_units not in ("mm", "m"):
            raise ValueError(f"mesh_units must be 'mm' or 'm', got {self.mesh_units!r}")
        if self.indenter not in INDENTERS:
            p = Path(self.indenter)
            if not p.is_file():
                raise IndenterError(f"indenter {self.indenter!r} is neither one of {', '.join(INDENTERS)} "
                                    "nor an existing mesh file")


@dataclass
class PressResult:
    config: PressConfig
    frame: TactileFrame
    reference: TactileFrame
    measured_depth_mm: float
    contact_area_mm2: float
    renders: int
    contact_points: int = 0           # PyBullet's contact points on the gel (the force does not count them)
    engine_normal_force_n: float = 0.0  # PyBullet's total normal force on the gel in the frame's read
    engine_stiffness_n_per_m: float = 0.0  # the gel's PyBullet stiffness after the last read


def load_indenter_mesh(path: str | Path, units: str = "mm"):
    """Load a user mesh with trimesh, in metres, lowest point at z = 0 and centred in x, y."""
    import trimesh
    path = Path(path)
    if not path.is_file():
        raise IndenterError(f"indenter mesh {path} not found")
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as exc:
        raise IndenterError(f"{path} is not a readable mesh ({type(exc).__name__}: {exc}); "
                            "use an .obj, .stl, .ply or .glb file") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise IndenterError(f"{path} holds no triangles; an indenter needs a surface mesh")
    mesh = mesh.copy()
    if units == "mm":
        mesh.apply_scale(1e-3)
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    ext = mesh.extents
    if ext.max() > 0.5 or ext.max() < 1e-4:
        raise IndenterError(f"{path} spans {ext.max():.4g} m after conversion from {units}; "
                            "check --mesh-units (a fingertip-scale indenter is 1-50 mm)")
    return mesh


def _add_indenter(world: World, cfg: PressConfig, workdir: Path):
    """Add the indenter with its lowest point at z = 0; returns (body, lowest-point offset)."""
    r = cfg.radius_mm / 1000.0
    mass = 0.05
    if cfg.indenter == "sphere":
        return world.add_primitive("indenter", "sphere", r, mass=mass, rgba=(0.8, 0.3, 0.2, 1)), r
    if cfg.indenter == "cylinder":
        # Lying along the sensor's x axis: a line contact.
        body = world.add_primitive("indenter", "cylinder", (r, 3 * r), mass=mass, rgba=(0.2, 0.5, 0.8, 1))
        return body, r
    if cfg.indenter == "cube":
        return world.add_primitive("indenter", "box", (r, r, r), mass=mass, rgba=(0.3, 0.7, 0.3, 1)), r
    if cfg.indenter == "edge":
        return world.add_primitive("indenter", "box", (2 * r, r, r), mass=mass, rgba=(0.7, 0.6, 0.2, 1)), r * math.sqrt(2)
    mesh = load_indenter_mesh(cfg.indenter, cfg.mesh_units)
    obj = workdir / "indenter.obj"
    mesh.export(str(obj))
    body = world.add_mesh("indenter", obj, mass=mass, rgba=(0.75, 0.75, 0.8, 1))
    # The body frame is the mesh frame, lowest point at z = 0; run_press measures it from the AABB.
    return body, 0.0


def _base_orientation(cfg: PressConfig) -> Rotation:
    if cfg.indenter == "cylinder":
        return Rotation.from_euler("y", 90, degrees=True)
    if cfg.indenter == "edge":
        return Rotation.from_euler("x", 45, degrees=True)
    return Rotation.identity()


def run_press(cfg: PressConfig) -> PressResult:
    """Press, shear and twist; returns the final frame and the no-contact reference."""
    with tempfile.TemporaryDirectory() as tmp, World(WorldConfig(physics_hz=480.0, control_hz=20.0)) as world:
        sensor_cfg = cfg.sensor
        t = sensor_cfg.gel.thickness_mm / 1000.0
        w_mm, h_mm = sensor_cfg.size_mm
        gel = world.add_primitive("gel", "box", (w_mm / 2000.0, h_mm / 2000.0, t / 2.0), mass=0.0,
                                  pose=Pose([0.0, 0.0, -t / 2.0]), rgba=(0.85, 0.85, 0.9, 1.0))
        sensor = GelSightSensor(world, gel, -1, Pose([0.0, 0.0, -t / 2.0]), sensor_cfg, seed=cfg.seed)
        # This rig imposes displacements. PyBullet's gel is rigid in shear, so with friction the
        # indenter could only follow a sideways command by sliding, and the constraint dragging it
        # would leave a static friction load set by the constraint's own lag (8 N for 0.4 mm), which
        # the sensor would read as shear. Frictionless in PyBullet, the indenter goes exactly where
        # commanded and the sensor's gel model does the rest: shear = the displacement since
        # contact, up to its friction limit (config friction * normal force / shear stiffness).
        world.pb.changeDynamics(gel.uid, -1, lateralFriction=0.0)
        body, low = _add_indenter(world, cfg, Path(tmp))
        # A 50 g, centimetre-sized indenter has so little rotational inertia that its rocking on the
        # stiff gel contact is far too fast for the 480 Hz step: a pressed cube wobbled by 1-3
        # degrees, leaving a tilted indentation (1.09 -> 0.93 mm across the face), stair-step edges
        # and friction forces nobody commanded. The indenter hangs on a constraint, so its inertia
        # changes no force at rest; 100x slows the rocking mode 10x, into what the step resolves.
        inertia = world.pb.getDynamicsInfo(body.uid, -1)[2]
        world.pb.changeDynamics(body.uid, -1, localInertiaDiagonal=[100.0 * v for v in inertia])
        rot0 = _base_orientation(cfg)
        # For a mesh, the body origin is its centre of mass: find the lowest point in that frame.
        if cfg.indenter not in INDENTERS:
            aabb_lo = world.pb.getAABB(body.uid)[0]
            com = world.pb.getBasePositionAndOrientation(body.uid)[0]
            low = com[2] - aabb_lo[2]
        start = np.array([0.0, 0.0, low + 0.5e-3])
        world.set_pose(body, Pose.from_rotation(start, rot0))
        reference = sensor.read()
        cid = world.pb.createConstraint(body.uid, -1, -1, -1, world.pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
                                        start.tolist(), childFrameOrientation=rot0.as_quat().tolist())

        def drive(pos, rot, steps):
            world.pb.changeConstraint(cid, jointChildPivot=list(pos), jointChildFrameOrientation=rot.as_quat().tolist(),
                                      maxForce=200.0)
            for _ in range(steps):
                world.step(substeps=4)
                frame = sensor.read()
            return frame

        def penetration_mm():
            cps = sensor.contacts()
            return max((-c[8] for c in cps), default=0.0) * 1000.0

        target_z = low - cfg.depth_mm / 1000.0
        # Descend in small steps so the gel's contact stays stable, then correct for compliance.
        for z in np.linspace(start[2], target_z, 12):
            drive((0.0, 0.0, z), rot0, 2)
        for _ in range(25):
            err = cfg.depth_mm - penetration_mm()
            if abs(err) < 0.005:
                break
            target_z -= err / 1000.0 * 0.8
            drive((0.0, 0.0, target_z), rot0, 3)
        # Shear and twist, in small increments so sticking and slipping are resolved on the way.
        n = 10
        sx, sy = (v / 1000.0 for v in cfg.shear_mm)
        frame = sensor.read()
        for i in range(1, n + 1):
            a = i / n
            rot = Rotation.from_euler("z", a * cfg.twist_deg, degrees=True) * rot0
            frame = drive((a * sx, a * sy, target_z), rot, 2)
        # The constraint is itself compliant: against the gel's friction it settles short of its
        # target and the indenter rolls a little (the stiffer the gel, the larger the friction and
        # the lag). Correct position and orientation until the indenter really sits at the commanded
        # shear and twist, as for the depth.
        want = np.array([sx, sy])
        want_rot = Rotation.from_euler("z", cfg.twist_deg, degrees=True) * rot0
        aim, aim_rot = want.copy(), want_rot
        for _ in range(25):
            frame = drive((aim[0], aim[1], target_z), aim_rot, 3)
            p, q = world.pb.getBasePositionAndOrientation(body.uid)
            err = want - np.asarray(p[:2])
            err_rot = (want_rot * Rotation.from_quat(q).inv()).as_rotvec()
            if np.abs(err).max() < 5e-6 and np.abs(err_rot).max() < math.radians(0.05):
                break
            aim = aim + err
            aim_rot = Rotation.from_rotvec(err_rot) * aim_rot
        measured = penetration_mm()
        area = float(frame.contact_mask.sum()) * sensor_cfg.mm_per_px ** 2
        return PressResult(config=cfg, frame=frame, reference=reference, measured_depth_mm=measured,
                           contact_area_mm2=area, renders=sensor.renders, contact_points=len(sensor.contacts()),
                           engine_stiffness_n_per_m=sensor.contact_stiffness_n_per_m,
                           engine_normal_force_n=sensor.engine_normal_force_n)


PRESS_FILES = ("tactile.png", "reference.png", "indentation.npy", "markers.npz", "frame.json", "contact_sheet.png")


def check_out_dir(out_dir: str | Path, allowed: tuple[str, ...] = PRESS_FILES) -> None:
    """Refuse a folder holding anything but what press writes there (see assets.outputs.check_out_dir)."""
    from assets.outputs import check_out_dir as check
    check(out_dir, allowed)


def write_press_outputs(result: PressResult, out_dir: str | Path) -> dict[str, Path]:
    """Write tactile.png, reference.png, indentation.npy, markers.npz, frame.json, contact_sheet.png.

    Raises:
        ValueError: the folder holds other files (see check_out_dir).
    """
    import cv2
    from tacsim.viz import contact_sheet
    out = Path(out_dir)
    check_out_dir(out)
    out.mkdir(parents=True, exist_ok=True)
    f, cfg = result.frame, result.config
    paths = {k: out / v for k, v in dict(tactile="tactile.png", reference="reference.png",
                                         indentation="indentation.npy", markers="markers.npz",
                                         frame="frame.json", contact_sheet="contact_sheet.png").items()}
    cv2.imwrite(str(paths["tactile"]), f.image[..., ::-1])
    cv2.imwrite(str(paths["reference"]), result.reference.image[..., ::-1])
    np.save(paths["indentation"], f.indentation_mm.astype(np.float32))
    np.savez(paths["markers"], initial=f.markers_initial, current=f.markers_current)
    info = {
        "indenter": cfg.indenter, "commanded_depth_mm": cfg.depth_mm,
        "measured_depth_mm": result.measured_depth_mm,
        "max_indentation_mm": float(f.indentation_mm.max()),
        "normal_force_n": f.normal_force_n, "shear_mm": list(f.shear_mm),
        "shear_force_n": list(f.shear_force_n), "twist_deg": math.degrees(f.twist_rad),
        "contact_area_mm2": result.contact_area_mm2, "contact_points": result.contact_points,
        "engine_normal_force_n": result.engine_normal_force_n,
        "engine_stiffness_n_per_m": result.engine_stiffness_n_per_m,
        "max_marker_displacement_px": float(np.abs(f.marker_displacement).max()) if len(f.markers_initial) else 0.0,
        "press_config": {k: v for k, v in asdict(cfg).items() if k != "sensor"},
        "sensor_config": cfg.sensor.to_dict(),
    }
    paths["frame"].write_text(json.dumps(info, indent=2))
    contact_sheet(f, title=f"{cfg.indenter}: depth {result.measured_depth_mm:.2f} mm, force {f.normal_force_n:.2f} N "
                  f"(PyBullet's {result.engine_normal_force_n:.2f} N), shear {math.hypot(*f.shear_mm):.3f} mm",
                  mm_per_px=cfg.sensor.mm_per_px).savefig(paths["contact_sheet"], dpi=110)
    return paths
