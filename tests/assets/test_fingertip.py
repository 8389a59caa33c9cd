"""The GelSight fingertip's published frames are where PyBullet finds its surfaces."""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest
from scipy.spatial.transform import Rotation

import assets

from .helpers import MM, bullet

MOUNT_P = np.array([0.3, -0.1, 0.5])
MOUNT_R = Rotation.from_euler("xyz", [90.0, -90.0, 0.0], degrees=True)  # the documented finger example


def _closest(body, cid, point):
    ball = pb.createCollisionShape(pb.GEOM_SPHERE, radius=1e-4, physicsClientId=cid)
    probe = pb.createMultiBody(0, ball, basePosition=list(point), physicsClientId=cid)
    pts = pb.getClosestPoints(body, probe, 0.1, physicsClientId=cid)
    pb.removeBody(probe, physicsClientId=cid)
    best = min(pts, key=lambda p: p[8])
    return np.asarray(best[5]), best[3]


def test_gel_surface_frame(built):
    tip = built["gelsight_fingertip"]
    p = assets.FingertipParams()
    gel_pose = tip.facts["gel_surface_pose_in_mount"]
    g_pos = np.asarray(gel_pose["position_mm"]) * MM
    g_rot = Rotation.from_quat(gel_pose["quaternion_xyzw"])
    assert np.allclose(g_pos, [0, 0, (p.housing_depth_mm + p.gel_thickness_mm) * MM])
    with bullet(gravity=False, ground=False) as cid:
        body = assets.load_pybullet(tip, MOUNT_P, MOUNT_R.as_quat(), fixed_base=True, client=cid)
        gel = assets.pybullet_link_index(body, "gel", cid)
        world_gel = MOUNT_R * g_rot
        centre = MOUNT_P + MOUNT_R.apply(g_pos)
        normal = world_gel.apply([0, 0, 1])
        # Probes above the sensing area's centre and corners meet the gel link on the surface plane.
        half = np.asarray(tip.facts["sensing_area_mm"]) * MM / 2
        for sx, sy in [(0, 0), (1, 1), (-1, 1), (1, -1), (-1, -1)]:
            target = centre + world_gel.apply([sx * half[0], sy * half[1], 0.0])
            hit, link = _closest(body, cid, target + 3 * MM * normal)
            assert link == gel
            assert np.allclose(hit, target, atol=2e-6)
        # The mount frame's origin is the centre of the housing's back face.
        hit, link = _closest(body, cid, MOUNT_P - 3 * MM * MOUNT_R.apply([0, 0, 1]))
        assert link == -1 and np.allclose(hit, MOUNT_P, atol=2e-6)


def test_gel_axes_follow_the_sensing_area(built):
    f = built["gelsight_fingertip"].facts
    assert f["sensing_area_mm"] == pytest.approx([20.3, 15.2])
    assert f["gel_size_mm"][0] >= f["sensing_area_mm"][0] and f["gel_size_mm"][1] >= f["sensing_area_mm"][1]
    gel_box = built["gelsight_fingertip"].meta["links"][1]["collision_boxes"][0]
    assert np.allclose(np.asarray(gel_box["size_m"]) / MM, [*f["gel_size_mm"], f["gel_thickness_mm"]])
    # The documented finger rotation is a proper rotation equal to its URDF rpy.
    m = np.asarray(f["example_finger_rotation"]["matrix_rows"])
    assert np.allclose(Rotation.from_euler("xyz", f["example_finger_rotation"]["urdf_rpy"]).as_matrix(), m)
    assert np.allclose(m, MOUNT_R.as_matrix())


def test_housing_size_is_gelsight_mini_like(built):
    ext = built["gelsight_fingertip"].meta["extents_mm"]
    assert ext == pytest.approx([32.0, 28.0, 24.0])
