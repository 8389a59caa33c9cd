"""The Franka + GelSight robot: composed URDF, impedance controller, coupled gripper (physics only)."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tacsim.robot import ControllerConfig, PandaGelSight, compose_urdf
from tacsim.transforms import Pose
from tacsim.world import World, WorldConfig

DOWN = Rotation.from_euler("x", np.pi)


@pytest.fixture(scope="module")
def fingertip():
    import assets
    return assets.build_asset("gelsight_fingertip")


@pytest.fixture()
def rig(fingertip, tmp_path):
    world = World(WorldConfig(render=False))
    world.add_primitive("table", "box", (0.6, 0.6, 0.02), pose=Pose([0.5, 0, -0.02]))
    robot = PandaGelSight(world, fingertip, tmp_path)
    robot.reset(tcp_pose=Pose.from_rotation([0.5, 0.0, 0.2], DOWN))
    yield world, robot
    world.close()


def _steps(world, robot, n, action=None):
    for _ in range(n):
        if action is not None:
            robot.apply_action(action)
        for _ in range(world.config.substeps):
            robot.substep()
            world.pb.stepSimulation()


def test_composed_urdf_has_sensor_and_tcp(fingertip, tmp_path):
    path = compose_urdf(fingertip, tmp_path)
    text = path.read_text()
    for name in ("gelsight_housing", "gelsight_gel", "tcp", "panda_leftfinger", "gelsight_mount"):
        assert f'"{name}"' in text
    assert compose_urdf(fingertip, tmp_path) == path  # idempotent


def test_decimated_arm_visuals_keep_the_shape(fingertip, tmp_path):
    """The arm's visual meshes are decimated for render speed; what the cameras see must stay the
    same surface: bounds within 2 mm (under a pixel of the fixed cameras at 224 px) and area within
    3 % of PyBullet's originals."""
    import xml.etree.ElementTree as ET
    import trimesh
    from tacsim.robot import PANDA_URDF, VISUAL_FACES_PER_LINK
    root = ET.parse(compose_urdf(fingertip, tmp_path)).getroot()
    checked = 0
    for visual in root.iter("visual"):
        for mesh in visual.iter("mesh"):
            path = Path(mesh.get("filename"))
            original = PANDA_URDF.parent / "meshes" / "visual" / path.name
            if not original.is_file() or path == original:
                continue  # the fingertip's own meshes, or arm links that use their collision mesh
            new, old = trimesh.load(str(path), force="mesh"), trimesh.load(str(original), force="mesh")
            assert len(new.faces) <= VISUAL_FACES_PER_LINK < len(old.faces)
            assert np.abs(new.bounds - old.bounds).max() < 2e-3, path.name
            assert new.area == pytest.approx(old.area, rel=0.03), path.name
            checked += 1
    assert checked == 6  # link1-6 (the hand and fingers keep full detail for the wrist camera)


def test_ik_reset_and_hold(rig):
    world, robot = rig
    start = robot.tcp_pose()
    assert np.linalg.norm(start.p - [0.5, 0, 0.2]) < 1e-3
    _steps(world, robot, 20, np.r_[np.zeros(6), 1.0])
    assert np.linalg.norm(robot.tcp_pose().p - start.p) < 1e-3
    s = robot.state()
    assert s.shape == (7,) and s.dtype == np.float32
    assert abs(s[6] - robot.max_width_m) < 1e-3


def test_tracks_a_step_target(rig):
    world, robot = rig
    goal = robot.tcp_pose().p + [0.03, -0.02, 0.02]
    q = robot.tcp_pose().q
    for _ in range(30):  # the target is re-clamped to max_pos_error_m of the tcp every control step
        robot.set_target(Pose(goal, q))
        _steps(world, robot, 1)
    assert np.linalg.norm(robot.tcp_pose().p - goal) < 1.5e-3


def test_pressing_force_is_bounded(rig):
    """Driving into the table: the target stays within max_pos_error, so the force is ~K * error."""
    world, robot = rig
    cfg = robot.config
    _steps(world, robot, 40, np.r_[0, 0, -1.0, 0, 0, 0, -1.0])
    table = world.bodies["table"].uid
    f = robot.contact_force_with(table)
    bound = cfg.pos_stiffness_n_per_m * cfg.max_pos_error_m
    assert 0.3 * bound < f < 1.5 * bound
    assert np.all(np.isfinite(robot.state()))


def test_fingers_are_coupled(rig):
    world, robot = rig
    robot.set_gripper(-0.5)
    _steps(world, robot, 10)
    q = robot.finger_q()
    assert abs(q[0] - q[1]) < 1e-3
    assert abs(robot.gripper_width() - 0.25 * robot.max_width_m) < 2e-3


def test_config_validation():
    with pytest.raises(ValueError, match="pos_stiffness"):
        ControllerConfig(pos_stiffness_n_per_m=float("nan"))


def test_the_render_mirror_follows_every_arm_link(fingertip, tmp_path):
    """SAPIEN's copy of each link (read in one batch per body) sits where PyBullet has that link."""
    world = World(WorldConfig(render=True))
    try:
        robot = PandaGelSight(world, fingertip, tmp_path)
        robot.reset(tcp_pose=Pose.from_rotation([0.45, 0.1, 0.25], DOWN))
        _steps(world, robot, 3, action=[0.5, -0.5, 0.2, 0.3, 0.0, -0.4, -1.0])
        world.sync_render()
        ents = robot.body.render_entities
        assert len(ents) >= 10
        for link, ent in ents.items():
            want = world.link_pose(robot.body, link)
            got = ent.get_pose()
            assert np.allclose(np.asarray(got.p), want.p, atol=1e-6), link
            assert abs(abs(float(np.dot(np.asarray(got.q), want.q))) - 1.0) < 1e-6, link
    finally:
        world.close()
