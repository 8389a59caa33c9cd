"""Every asset loads in PyBullet and SAPIEN at the same asset-frame pose with the same scale:
PyBullet's collision surfaces agree ray by ray with the cached parts, SAPIEN's collision and render
vertices sit on the cached meshes, and PyBullet's visual shapes put the visual mesh in place."""

from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest
from scipy.spatial.transform import Rotation

import assets
from assets.mesh_io import read_obj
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


def _surface_offset(points, hulls_world, absolute=False):
    """For each point, the smallest over hulls of its largest face-plane distance (positive outside
    every hull), or with ``absolute`` of its magnitude (0 on the surface of some hull: overlapping
    CoACD parts put surface points of one part inside another)."""
    from scipy.spatial import ConvexHull

    best = np.full(len(points), np.inf)
    for h in hulls_world:
        eq = ConvexHull(h).equations
        d = (points @ eq[:, :3].T + eq[:, 3]).max(axis=1)
        best = np.minimum(best, np.abs(d) if absolute else d)
    return best


@pytest.mark.parametrize("name", NAMES)
def test_pybullet_collision_matches_cached_hulls(name, built):
    """PyBullet's closest points to probes all around the posed body lie on the cached convex parts,
    posed by hand: PyBullet's collision geometry has the asset's pose and scale (and a 1 um margin).
    (Closest points, not rays: Bullet's ray casts against convex shapes are approximate, off by up to
    a few mm at grazing angles; its GJK closest points are exact points of the shapes.)"""
    from scipy.spatial import ConvexHull

    b = built[name]
    hulls = []
    for link in b.links:
        lp, lq = b.link_in_asset(link)
        r_link = Rotation.from_quat(lq)
        hulls += [POSE_R.apply(r_link.apply(v) + lp) + POSE_P for v in b.hulls(link)]
    # Probes 2 mm off random face centroids (GJK's witness points drift with the distance: keep close).
    rng = np.random.default_rng(1)
    probes = []
    for h in [hulls[i] for i in rng.choice(len(hulls), size=min(len(hulls), 30), replace=False)]:
        ch = ConvexHull(h)
        for f in rng.choice(len(ch.simplices), size=4):
            probes.append(h[ch.simplices[f]].mean(0) + 2e-3 * ch.equations[f, :3])
    probes = np.asarray(probes)
    probes = probes[_surface_offset(probes, hulls) > 1e-3]
    with bullet(gravity=False, ground=False) as cid:
        body = assets.load_pybullet(b, POSE_P, POSE_Q, fixed_base=True, client=cid)
        ball = pb.createCollisionShape(pb.GEOM_SPHERE, radius=1e-4, physicsClientId=cid)
        on_body = []
        for q in probes:
            probe = pb.createMultiBody(0, ball, basePosition=q.tolist(), physicsClientId=cid)
            pts = pb.getClosestPoints(body, probe, 1.0, physicsClientId=cid)
            on_body.append(min(pts, key=lambda p: p[8])[5])
            pb.removeBody(probe, physicsClientId=cid)
    assert len(probes) >= 4
    offset = _surface_offset(np.asarray(on_body), hulls, absolute=True)
    # GJK's witness points are exact to ~1 um on most analytic parts (tens of um near the 220 mm
    # plate) but drift by up to ~0.25 mm on the ~1000-vertex CoACD parts. Box primitives on child links keep PyBullet's 1 mm margin, which rounds
    # their edges and corners: a closest point there can sit up to (sqrt(3) - 1) mm off the sharp box.
    if any(link["collision_boxes"] for link in b.meta["links"][1:]):
        tol = 0.75e-3
    elif any(link["hulls_coacd"] for link in b.meta["links"]):
        tol = 0.3e-3
    else:
        tol = 0.1e-3
    assert np.median(offset) < 0.05e-3 and np.max(offset) < tol, offset


@pytest.fixture()
def sapien_scene():
    sapien = pytest.importorskip("sapien")
    try:
        return sapien.Scene()
    except RuntimeError as exc:  # no Vulkan device
        pytest.skip(f"SAPIEN render device unavailable: {exc}")


@pytest.mark.render
@pytest.mark.parametrize("name", NAMES)
def test_sapien_pose_and_scale_match(name, built, sapien_scene):
    """SAPIEN's collision shapes sit exactly on the cached parts (PhysX cooks each part down to a
    subset of its vertices, so the vertices are compared, not the surfaces), its boxes equal the
    URDF's, and its render vertices equal the cached visual mesh posed the same way."""
    import sapien
    from scipy.spatial import cKDTree

    b = built[name]
    obj = assets.load_sapien(b, sapien_scene, POSE_P, POSE_Q, fixed_base=True)
    entities = [link.entity for link in obj.links] if hasattr(obj, "links") else [obj]
    ref, boxes = [], []
    for link in b.meta["links"]:
        lp, lq = b.link_in_asset(link["name"])
        r_link = POSE_R * Rotation.from_quat(lq)
        ref += [r_link.apply(v) + POSE_R.apply(lp) + POSE_P for v in b.hulls(link["name"])]
        for box in link["collision_boxes"]:
            boxes.append((np.asarray(box["size_m"]) / 2, r_link.apply(box["xyz_m"]) + POSE_R.apply(lp) + POSE_P))
    tree = cKDTree(np.vstack(ref))
    n_convex = n_box = 0
    for e in entities:
        body = e.find_component_by_type(sapien.physx.PhysxRigidBaseComponent)
        for shape in body.collision_shapes:
            m = (e.pose * shape.local_pose).to_transformation_matrix()
            if isinstance(shape, sapien.physx.PhysxCollisionShapeBox):
                n_box += 1
                assert any(np.allclose(shape.half_size, h, atol=1e-7) and np.allclose(m[:3, 3], c, atol=1e-7)
                           for h, c in boxes)
            else:
                n_convex += 1
                w = (shape.get_vertices() * shape.get_scale()) @ m[:3, :3].T + m[:3, 3]
                dist, _ = tree.query(w)
                assert dist.max() < 1e-6
    assert n_convex + n_box == b.hull_count and n_box == len(boxes)

    world = []
    for e in entities:
        rb = e.find_component_by_type(sapien.render.RenderBodyComponent)
        if rb is None:
            continue
        for shape in rb.render_shapes:
            m = (e.pose * shape.local_pose).to_transformation_matrix()
            for part in shape.parts:
                world.append((part.vertices * shape.scale) @ m[:3, :3].T + m[:3, 3])
    world = np.vstack(world)
    expected = POSE_R.apply(np.vstack([v for _, v, _ in read_obj(b.visual)])) + POSE_P
    assert np.allclose(world.min(0), expected.min(0), atol=1e-6)
    assert np.allclose(world.max(0), expected.max(0), atol=1e-6)
    dist, _ = cKDTree(expected).query(world)
    assert dist.max() < 1e-6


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
            if not fname:  # the invisible thread-stop link
                continue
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
