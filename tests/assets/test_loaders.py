"""Every asset loads in PyBullet and SAPIEN at the same asset-frame pose with the same scale:
collision surfaces agree ray by ray, visual vertices agree with the cached visual mesh."""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest
from scipy.spatial.transform import Rotation

import assets
from assets.build import read_obj
from assets.registry import ASSETS

from .helpers import MM, bullet

NAMES = list(ASSETS)
POSE_P = np.array([0.12, -0.05, 0.2])
POSE_R = Rotation.from_euler("xyz", [4.0, -3.0, 30.0], degrees=True)
POSE_Q = POSE_R.as_quat()


def _rays(asset, n=40, seed=0):
    """Rays from a sphere around the (posed) asset toward points near its centre."""
    rng = np.random.default_rng(seed)
    ext = np.asarray(asset.meta["extents_mm"]) * MM
    lo = np.min(read_obj(asset.visual)[0][1], axis=0)
    centre_asset = lo + ext / 2 if len(read_obj(asset.visual)) == 1 else np.mean(
        [v.mean(0) for _, v, _ in read_obj(asset.visual)], axis=0)
    centre = POSE_P + POSE_R.apply(centre_asset)
    radius = np.linalg.norm(ext) * 0.75
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    starts = centre + radius * d
    targets = centre + rng.uniform(-0.3, 0.3, size=(n, 3)) * ext
    return starts, targets


def _pybullet_hits(asset, starts, ends):
    with bullet(gravity=False, ground=False) as cid:
        body = assets.load_pybullet(asset, POSE_P, POSE_Q, fixed_base=True, client=cid)
        hits = pb.rayTestBatch(starts.tolist(), ends.tolist(), physicsClientId=cid)
        assert all(h[0] in (-1, body) for h in hits)
    return np.array([h[2] if h[0] >= 0 else np.nan for h in hits]) * np.linalg.norm(ends - starts, axis=1)


@pytest.mark.parametrize("name", NAMES)
def test_pybullet_body_matches_meta(name, built):
    b = built[name]
    with bullet(gravity=False, ground=False) as cid:
        body = assets.load_pybullet(b, POSE_P, POSE_Q, client=cid)
        for li, link in zip(range(-1, pb.getNumJoints(body, physicsClientId=cid)), b.meta["links"]):
            info = pb.getDynamicsInfo(body, li, physicsClientId=cid)
            assert info[0] == pytest.approx(link["mass_kg"])
            assert np.allclose(info[2], link["inertia_diag_kgm2"], rtol=1e-6)
            assert np.allclose(info[3], 0, atol=1e-9)  # inertial frame = link frame
            if li == -1 and not link["collision_boxes"]:
                assert info[11] == assets.PYBULLET_COLLISION_MARGIN_M  # not PyBullet's 1 mm
        pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=cid)
        back_p, back_q = assets.base_to_asset(b, pos, orn)
    assert np.allclose(back_p, POSE_P, atol=1e-9)
    assert abs(abs(np.dot(back_q, POSE_Q)) - 1) < 1e-9


@pytest.fixture(scope="module")
def sapien_scene():
    sapien = pytest.importorskip("sapien")
    try:
        return sapien.Scene()
    except RuntimeError as exc:  # no Vulkan device
        pytest.skip(f"SAPIEN render device unavailable: {exc}")


@pytest.mark.render
@pytest.mark.parametrize("name", NAMES)
def test_sapien_and_pybullet_agree(name, built, sapien_scene):
    import sapien

    b = built[name]
    obj = assets.load_sapien(b, sapien_scene, POSE_P, POSE_Q, fixed_base=True)
    sapien_scene.step()  # articulations enter PhysX's scene queries on the first step
    entities = [link.entity for link in obj.links] if hasattr(obj, "links") else [obj]
    try:
        # Collision: the same rays hit at the same distance in both engines.
        starts, targets = _rays(b)
        dirs = targets - starts
        length = np.linalg.norm(dirs, axis=1, keepdims=True)
        ends = starts + dirs / length * (2 * length)
        d_pb = _pybullet_hits(b, starts, ends)
        d_sp = []
        for s, dvec, L in zip(starts, dirs / length, 2 * length[:, 0]):
            hit = sapien_scene.physx_system.raycast(s.tolist(), dvec.tolist(), float(L))
            d_sp.append(np.nan if hit is None else hit.distance)
        d_sp = np.array(d_sp)
        assert np.sum(~np.isnan(d_pb)) >= 10
        assert np.array_equal(np.isnan(d_pb), np.isnan(d_sp))
        ok = ~np.isnan(d_pb)
        assert np.max(np.abs(d_pb[ok] - d_sp[ok])) < 0.05 * MM

        # Visual: SAPIEN's render vertices, in the world, equal the cached visual mesh posed the same way.
        world = []
        for e in entities:
            rb = e.find_component_by_type(sapien.render.RenderBodyComponent)
            if rb is None:
                continue
            for shape in rb.render_shapes:
                m = (e.pose * shape.local_pose).to_transformation_matrix()
                for part in shape.parts:
                    v = part.vertices * shape.scale
                    world.append(v @ m[:3, :3].T + m[:3, 3])
        world = np.vstack(world)
        expected = np.vstack([v for _, v, _ in read_obj(b.visual)])
        expected = POSE_R.apply(expected) + POSE_P
        assert np.allclose(world.min(0), expected.min(0), atol=1e-6)
        assert np.allclose(world.max(0), expected.max(0), atol=1e-6)
        assert len(world) >= len(np.unique(np.round(expected, 7), axis=0))
    finally:
        for e in entities:
            sapien_scene.remove_entity(e)


@pytest.mark.parametrize("name", NAMES)
def test_pybullet_visual_shapes_match_visual_mesh(name, built):
    """PyBullet's visual shapes (file, local frame, scale) put the visual mesh where the asset says."""
    b = built[name]
    expected = POSE_R.apply(np.vstack([v for _, v, _ in read_obj(b.visual)])) + POSE_P
    world = []
    with bullet(gravity=False, ground=False) as cid:
        body = assets.load_pybullet(b, POSE_P, POSE_Q, fixed_base=True, client=cid)
        for vs in pb.getVisualShapeData(body, physicsClientId=cid):
            li, scale, fname, lpos, lorn = vs[1], vs[3], vs[4].decode(), vs[5], vs[6]
            if li == -1:
                # visual frame is relative to the base's inertial frame = link frame here
                lp, lq = pb.getBasePositionAndOrientation(body, physicsClientId=cid)
            else:
                lp, lq = pb.getLinkState(body, li, physicsClientId=cid)[4:6]
            r = Rotation.from_quat(lq) * Rotation.from_quat(lorn)
            for _, v, _ in read_obj(fname):
                world.append(r.apply(v * np.asarray(scale)) + Rotation.from_quat(lq).apply(lpos) + lp)
    world = np.vstack(world)
    assert np.allclose(world.min(0), expected.min(0), atol=1e-6)
    assert np.allclose(world.max(0), expected.max(0), atol=1e-6)
