"""The two-engine world: determinism across processes, and SAPIEN's mirror matching PyBullet."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from tacsim.camera import CameraConfig, look_at
from tacsim.transforms import Pose
from tacsim.world import World, WorldConfig

SEQUENCE = textwrap.dedent("""
    import hashlib, os, numpy as np, pybullet_data
    from tacsim.world import World, WorldConfig
    from tacsim.transforms import Pose
    rng = np.random.default_rng(1234)
    w = World(WorldConfig(render=False))
    w.add_primitive("floor", "box", (0.5, 0.5, 0.01), pose=Pose([0, 0, -0.01]))
    boxes = [w.add_primitive(f"b{i}", "box", (0.02, 0.03, 0.02), mass=0.2,
                             pose=Pose([0.3 + 0.05 * i, 0.0, 0.05 + 0.06 * i])) for i in range(4)]
    arm = w.load_urdf(os.path.join(pybullet_data.getDataPath(), "franka_panda/panda.urdf"), "panda",
                      fixed_base=True)
    for t in range(60):
        q = rng.uniform(-0.5, 0.5, 7)
        for j in range(7):
            w.pb.setJointMotorControl2(arm.uid, j, w.pb.POSITION_CONTROL, targetPosition=float(q[j]), force=80)
        w.step()
    print(hashlib.sha256(w.state_digest()).hexdigest())
""")


def test_two_fresh_processes_give_bit_identical_states():
    outs = [subprocess.run([sys.executable, "-c", SEQUENCE], capture_output=True, text=True, check=True)
            .stdout.strip().splitlines()[-1] for _ in range(2)]
    assert outs[0] == outs[1] and len(outs[0]) == 64


def test_config_rejects_non_integer_substeps():
    with pytest.raises(ValueError, match="whole multiple"):
        WorldConfig(physics_hz=500, control_hz=15)
    assert WorldConfig(physics_hz=480, control_hz=20).substeps == 24


URDF = """<?xml version="1.0"?>
<robot name="offset">
  <link name="base">
    <inertial><origin xyz="0.03 0.01 0" rpy="0 0 0"/><mass value="1"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 0.02" rpy="0 0 0"/><geometry><box size="0.08 0.05 0.04"/></geometry></visual>
    <collision><origin xyz="0 0 0.02" rpy="0 0 0"/><geometry><box size="0.08 0.05 0.04"/></geometry></collision>
  </link>
  <link name="arm">
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 0.06" rpy="0.3 0 0"/><geometry><cylinder radius="0.015" length="0.1"/></geometry></visual>
    <collision><origin xyz="0 0 0.06" rpy="0.3 0 0"/><geometry><cylinder radius="0.015" length="0.1"/></geometry></collision>
  </link>
  <joint name="j" type="revolute"><parent link="base"/><child link="arm"/>
    <origin xyz="0.02 0 0.04" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
</robot>
"""


def _rendered_world_points(cam):
    pos = cam.position()
    gl = pos[pos[..., 3] < 1][:, :3]
    # OpenGL camera axes (x right, y up, z back) -> SAPIEN camera frame (x fwd, y left, z up).
    local = np.stack([-gl[:, 2], -gl[:, 0], gl[:, 1]], axis=1)
    return Pose(cam.entity.pose.p, cam.entity.pose.q).apply(local)


def test_sapien_mirror_matches_pybullet_primitives():
    """Points SAPIEN renders must lie on PyBullet's surfaces: ray-cast to each rendered point."""
    with World(WorldConfig()) as w:
        w.add_primitive("sphere", "sphere", 0.02, pose=Pose([0.03, 0.03, 0.12]))
        w.add_primitive("cyl", "cylinder", (0.012, 0.06), pose=Pose([-0.03, -0.03, 0.12], [0.9, 0.3, 0.3, 0.0]))
        cam = w.add_camera(CameraConfig("check", 96, 72, fovy_deg=50, near=0.01, far=2.0),
                           pose=look_at([0.17, 0.12, 0.24], [0.0, 0.0, 0.11]))
        w.update_render()
        cam.take_picture()
        pts = _rendered_world_points(cam)
        assert len(pts) > 100
        origin = np.asarray(cam.entity.pose.p, np.float64)
        res = w.pb.rayTestBatch([origin.tolist()] * len(pts), (origin + (pts - origin) * 1.05).tolist())
        ok = np.array([r[0] >= 0 for r in res])
        assert ok.mean() > 0.97
        err = np.linalg.norm(np.array([r[3] for r in res])[ok] - pts[ok], axis=1)
        # Finely tessellated visuals vs exact collision shapes: PyBullet adds a collision margin, and
        # rays that graze a silhouette land a few mm apart. A wrong pose or size errs by centimetres.
        assert np.median(err) < 1e-3 and np.percentile(err, 90) < 3e-3


def test_urdf_visuals_sit_in_the_link_frame_not_the_inertial_frame(tmp_path):
    """PyBullet reports visual frames relative to the URDF link frame; a mirror that used the inertial
    (centre-of-mass) frame would shift this URDF's box by its 30 mm inertial offset."""
    urdf = tmp_path / "offset.urdf"
    urdf.write_text(URDF)
    with World(WorldConfig()) as w:
        w.pb.setGravity(0, 0, 0)
        body = w.load_urdf(urdf, "offset", pose=Pose([0.1, -0.05, 0.0]), fixed_base=True)
        w.pb.resetJointState(body.uid, 0, 1.2)  # swing the arm out of the way of the top view
        w.sync_render()
        cam = w.add_camera(CameraConfig("top", 200, 200, orthographic=True, ortho_half_width=0.1,
                                        ortho_half_height=0.1, near=0.0, far=1.0),
                           pose=look_at([0.1, -0.05, 0.5], [0.1, -0.05, 0.0], up=(1.0, 0.0, 0.0)))
        w.update_render()
        cam.take_picture()
        pts = _rendered_world_points(cam)
        box = pts[np.abs(pts[:, 2] - 0.04) < 1e-3]      # the box's top face, z = 0.04
        assert len(box) > 500
        px = 0.2 / 200
        assert box[:, 0].min() == pytest.approx(0.1 - 0.04, abs=1.5 * px)
        assert box[:, 0].max() == pytest.approx(0.1 + 0.04, abs=1.5 * px)
        assert box[:, 1].min() == pytest.approx(-0.05 - 0.025, abs=1.5 * px)
        assert box[:, 1].max() == pytest.approx(-0.05 + 0.025, abs=1.5 * px)
        # And the same box in PyBullet.
        lo, hi = w.pb.getAABB(body.uid, -1)
        assert np.allclose(lo[:2], [0.06, -0.075], atol=2e-3) and np.allclose(hi[:2], [0.14, -0.025], atol=2e-3)


def test_bodies_are_loaded_once():
    with World(WorldConfig(render=False)) as w:
        w.add_primitive("a", "sphere", 0.01)
        with pytest.raises(ValueError, match="loaded once"):
            w.add_primitive("a", "sphere", 0.01)


def test_primitive_sizes_are_checked():
    with World(WorldConfig(render=False)) as w:
        with pytest.raises(ValueError, match="half extents"):
            w.add_primitive("b", "box", (0.1, -0.1, 0.1))
        with pytest.raises(ValueError, match="unknown primitive"):
            w.add_primitive("c", "torus", 0.1)


def test_a_closed_worlds_render_system_is_reused_empty_and_never_shared():
    """Render systems are recycled (a new one costs seconds of lavapipe set-up): the next World must
    not see anything of the closed one, and two live Worlds must not share one."""
    cam = CameraConfig("c", width=32, height=32, near=0.01, far=2.0)
    eye = look_at((0.5, 0.0, 0.0), (0.0, 0.0, 0.0))

    def depth(world):
        c = world.cameras.get("c") or world.add_camera(cam, pose=eye)
        world.update_render()
        c.take_picture()
        return c.depth()

    a = World()
    a.add_primitive("ball", "sphere", 0.05)
    assert depth(a).max() > 0  # the ball is seen
    system = a._render_system
    a.close()
    b = World()
    try:
        assert b._render_system is system
        assert not depth(b).any()  # nothing of the closed world is left
        with World() as c:
            assert c._render_system is not system
            c.add_primitive("ball", "sphere", 0.05)
            assert not depth(b).any() and depth(c).max() > 0
    finally:
        b.close()


UNREAD_PICTURE = textwrap.dedent("""
    import os, signal, threading
    from tacsim.camera import CameraConfig, look_at
    from tacsim.world import World
    w = World()
    w.add_primitive("ball", "sphere", 0.05)
    cam = w.add_camera(CameraConfig("c", width=32, height=32), pose=look_at((0.5, 0, 0), (0, 0, 0)))
    w.update_render()
    # A Ctrl-C during the process's first picture (seconds of lavapipe shader work): KeyboardInterrupt
    # is raised when take_picture returns, before the picture is read.
    threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT)).start()
    try:
        cam.take_picture()
        cam.depth()
    except KeyboardInterrupt:
        print("interrupted", flush=True)
    finally:
        w.close()
    print("closed", flush=True)
""")


@pytest.mark.slow
def test_closing_a_world_with_an_unread_picture_does_not_crash():
    """Issue 33 item 2: Ctrl-C in a command's first seconds segfaulted (exit 139) in World.close."""
    r = subprocess.run([sys.executable, "-c", UNREAD_PICTURE], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.split() == ["interrupted", "closed"], (r.returncode, r.stdout, r.stderr)


def test_a_marker_is_seen_by_the_cameras_and_not_by_the_physics():
    """World.add_marker (issue 29's red target post): the cameras see it where it was put, PyBullet holds no
    body for it (a collision-free body still moved the gel's numerics), and the gel's depth camera, which
    draws only what touches the gel (render_only), never draws it."""
    with World(WorldConfig()) as w:
        w.add_primitive("floor", "box", (0.2, 0.2, 0.01), pose=Pose([0, 0, -0.01]), rgba=(0.2, 0.6, 0.2, 1))
        bodies = w.pb.getNumBodies()
        w.add_marker("target", "cylinder", (0.01, 0.04), pose=Pose([0.0, 0.0, 0.02]), rgba=(0.9, 0.05, 0.05, 1))
        assert w.pb.getNumBodies() == bodies and "target" not in w.bodies
        cam = w.add_camera(CameraConfig("check", 64, 48, fovy_deg=50, near=0.01, far=2.0),
                           pose=look_at([0.25, 0.0, 0.15], [0.0, 0.0, 0.02]))

        def red_columns():
            w.update_render()
            cam.take_picture()
            rgb = cam.rgb().astype(int)
            red = (rgb[..., 0] > 150) & (rgb[..., 1] < 80) & (rgb[..., 2] < 80)
            return np.nonzero(red.any(axis=0))[0]

        centre = red_columns()
        assert len(centre) > 3 and abs(centre.mean() - 31.5) < 4  # in the middle of the picture
        w.set_marker_pose("target", Pose([0.0, 0.06, 0.02]))  # moved sideways: the red moves in the image
        assert abs(red_columns().mean() - centre.mean()) > 5
        with w.render_only([]):
            assert len(red_columns()) == 0
        assert len(red_columns()) > 3
        with pytest.raises(ValueError, match="already exists"):
            w.add_marker("target", "sphere", 0.01)
