"""The bulb's visual mesh carries a real right-handed helix at 7 TPI, and the socket's female thread
mates with it: measured by casting rays (PyBullet, concave triangle mesh) at the cached visual files."""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest

import assets

from .helpers import MM, bullet

PITCH_MM = 25.4 / 7


def _ray_radii(obj_path, offset_mm, z_mm, theta, inward: bool) -> np.ndarray:
    """Radius (mm, asset frame) where horizontal rays at height z and angle theta first meet the mesh."""
    with bullet(gravity=False, ground=False) as cid:
        shape = pb.createCollisionShape(pb.GEOM_MESH, fileName=str(obj_path), flags=pb.GEOM_FORCE_CONCAVE_TRIMESH,
                                        physicsClientId=cid)
        pb.createMultiBody(0, shape, basePosition=(np.asarray(offset_mm) * MM).tolist(), physicsClientId=cid)
        d = np.array([math.cos(theta), math.sin(theta), 0.0])
        r0, r1 = (40.0, 0.0) if inward else (0.0, 40.0)
        starts = [((d * r0 + [0, 0, z]) * MM).tolist() for z in z_mm]
        ends = [((d * r1 + [0, 0, z]) * MM).tolist() for z in z_mm]
        hits = pb.rayTestBatch(starts, ends, physicsClientId=cid)
    pts = np.array([h[3] for h in hits]) / MM
    assert all(h[0] >= 0 for h in hits), "a ray missed the mesh"
    return np.hypot(pts[:, 0], pts[:, 1])


def _fit(z: np.ndarray, r: np.ndarray) -> tuple[float, float, float]:
    """Least-squares r = a + b cos(2 pi (z - z0) / P): returns (P, z0 of a crest (max r), b)."""
    best = None
    for period in np.linspace(3.0, 4.4, 1401):
        w = 2 * math.pi / period
        basis = np.column_stack([np.ones_like(z), np.cos(w * z), np.sin(w * z)])
        coef, res, *_ = np.linalg.lstsq(basis, r, rcond=None)
        err = float(np.sum((basis @ coef - r) ** 2))
        if best is None or err < best[0]:
            best = (err, period, coef)
    _, period, (a, c, s) = best
    z0 = (math.atan2(s, c) / (2 * math.pi / period)) % period
    return period, z0, math.hypot(c, s)


def _shell(built):
    bulb = built["lightbulb"]
    lp, _ = bulb.link_in_asset("bulb")
    return bulb.directory / "links/bulb/visual_shell.obj", lp / MM


def test_bulb_thread_pitch_is_7_tpi(built):
    p = assets.LightbulbParams()
    path, offset = _shell(built)
    z = np.arange(p.thread_start_z_mm + 1.0, p.thread_start_z_mm + p.thread_length_mm - 2.0, 0.05)
    r = _ray_radii(path, offset, z, 0.0, inward=True)
    period, _, amp = _fit(z, r)
    assert period == pytest.approx(PITCH_MM, abs=0.01)
    assert 2 * amp == pytest.approx(p.thread_depth_mm, abs=0.05)
    assert r.max() == pytest.approx(p.base_major_diameter_mm / 2, abs=0.02)
    assert r.min() == pytest.approx(p.base_major_diameter_mm / 2 - p.thread_depth_mm, abs=0.02)
    assert built["lightbulb"].facts["thread_pitch_mm"] == pytest.approx(PITCH_MM, rel=1e-9)


def test_bulb_thread_is_a_right_handed_helix(built):
    """The crests advance by pitch * theta / 2 pi as theta turns counter-clockwise (not rings)."""
    p = assets.LightbulbParams()
    path, offset = _shell(built)
    z = np.arange(p.thread_start_z_mm + 1.0, p.thread_start_z_mm + p.thread_length_mm - 2.0, 0.05)
    z0 = {}
    for quarter in range(4):
        _, z0[quarter], _ = _fit(z, _ray_radii(path, offset, z, quarter * math.pi / 2, inward=True))
    for quarter in (1, 2, 3):
        shift = (z0[quarter] - z0[0]) % PITCH_MM
        assert shift == pytest.approx(quarter * PITCH_MM / 4, abs=0.02)


def test_socket_thread_mates_with_seated_bulb(built):
    """Socket bore (visual) minus seated bulb shell (visual) = the clearance, all along the thread."""
    p = assets.LightbulbParams()
    sock = built["bulb_socket"]
    floor = sock.facts["seated_origin_z_mm"]
    spath = sock.directory / "links/socket/visual_porcelain.obj"
    soff = sock.link_in_asset("socket")[0] / MM
    bpath, boff = _shell(built)
    z_lo = floor + p.thread_start_z_mm + 1.0
    z_hi = sock.facts["thread_stop_z_mm"] - p.pitch_mm / 4 - 0.5
    z = np.arange(z_lo, z_hi, 0.1)
    for theta in (0.0, 2.0, 4.0):
        bore = _ray_radii(spath, soff, z, theta, inward=False)
        shell = _ray_radii(bpath, boff + [0, 0, floor], z, theta, inward=True)
        gap = bore - shell
        assert gap.min() == pytest.approx(p.socket_clearance_mm, abs=0.03)
        assert gap.max() == pytest.approx(p.socket_clearance_mm, abs=0.03)
        period, _, _ = _fit(z, bore)
        assert period == pytest.approx(PITCH_MM, abs=0.01)


def test_screw_relation_and_engagement_facts(built):
    p = assets.LightbulbParams()
    f = built["bulb_socket"].facts
    assert f["engaged_origin_z_mm"] - f["seated_origin_z_mm"] == pytest.approx(f["turns_to_seat"] * PITCH_MM)
    assert f["mouth_z_mm"] - f["thread_stop_z_mm"] == pytest.approx(p.engagement_depth_mm)
    # The engaged yaw is the yaw at which the screw relation puts the bulb at the engaged height.
    assert f["engaged_yaw_deg"] == pytest.approx((f["turns_to_seat"] * 360.0) % 360.0)
