"""Insertion pairs, measured on the collision geometry read back from the cache.

* clearance: PyBullet's closest-point distance (margin 0) between the URDFs at the probe pose, and an
  independent vertex-to-face-plane measurement on the collision OBJ files, both equal the configured
  clearance within 0.05 mm; lateral shifts just below / above the clearance do not / do collide;
* physics: an aligned part dropped under gravity goes in (to full depth, or onto the bulb's thread
  stop), a part offset by more than the clearance stays on top, one offset by less goes in.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pybullet as pb
import pytest

import assets
from assets.pairs import PAIRS

from .helpers import MM, bullet, min_distance_mm, world_hulls_mm

PAIR_IDS = [f"{p.part}->{p.counterpart}" for p in PAIRS]
TOL_MM = 0.05


def _load_pair(pr, built, cid, part_origin_mm, fixed_part=True):
    counter = assets.load_pybullet(built[pr.counterpart], (0, 0, 0), fixed_base=True, client=cid)
    part = assets.load_pybullet(built[pr.part], np.asarray(part_origin_mm, float) * MM, fixed_base=fixed_part,
                                client=cid)
    return part, counter


def _edge_points(hulls: list[np.ndarray], step_mm: float = 0.5) -> np.ndarray:
    """Points along every edge of every convex hull (vertices included), ``step_mm`` apart."""
    from scipy.spatial import ConvexHull

    out = []
    for h in hulls:
        simp = ConvexHull(h).simplices
        edges = np.unique(np.sort(np.vstack([simp[:, [0, 1]], simp[:, [1, 2]], simp[:, [0, 2]]]), axis=1), axis=0)
        a, b = h[edges[:, 0]], h[edges[:, 1]]
        n = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / step_mm)).astype(int)
        for ai, bi, ni in zip(a, b, n):
            t = np.linspace(0.0, 1.0, ni + 1)[:, None]
            out.append(ai + t * (bi - ai))
    return np.vstack(out)


def _plane_gap_mm(points: np.ndarray, hulls: list[np.ndarray]) -> float:
    """Smallest over points of the largest signed face-plane distance to each convex hull: the exact
    point-to-hull distance whenever the nearest hull feature is a face (the case for a prism in a
    polygonal bore, sampled along its edges)."""
    from scipy.spatial import ConvexHull

    best = np.inf
    pts = points
    for h in hulls:
        eq = ConvexHull(h).equations  # n . x + d <= 0 inside, |n| = 1
        signed = pts @ eq[:, :3].T + eq[:, 3]
        best = min(best, float(signed.max(axis=1).min()))
    return best


@pytest.mark.parametrize("pr", PAIRS, ids=PAIR_IDS)
def test_clearance_pybullet_equals_configured(pr, built):
    params = pr.params_cls()
    c = pr.clearance(params)
    with bullet(gravity=False, ground=False) as cid:
        part, counter = _load_pair(pr, built, cid, pr.probe_origin_mm(params))
        gap = min_distance_mm(part, counter, cid)
    assert gap == pytest.approx(c, abs=TOL_MM)
    # The meta records the same measurement, made at build time on the in-memory hulls.
    recorded = built[pr.counterpart].facts["clearance_measured_mm"][f"{pr.part}->{pr.counterpart}"]
    assert recorded == pytest.approx(c, abs=TOL_MM)


@pytest.mark.parametrize("pr", PAIRS, ids=PAIR_IDS)
def test_clearance_on_obj_files_equals_configured(pr, built):
    params = pr.params_cls()
    c = pr.clearance(params)
    part = world_hulls_mm(built[pr.part], pr.probe_origin_mm(params))
    counter = world_hulls_mm(built[pr.counterpart], (0, 0, 0))
    gap = min(_plane_gap_mm(_edge_points(part), counter), _plane_gap_mm(_edge_points(counter), part))
    assert gap == pytest.approx(c, abs=TOL_MM)


@pytest.mark.parametrize("pr", PAIRS, ids=PAIR_IDS)
def test_lateral_shift_collides_only_beyond_clearance(pr, built):
    """Shifted sideways by clearance - 0.05 mm in 8 directions (the square peg: along its 4 sides) the
    part stays free; by clearance + 0.1 mm (the bore polygons add at most 0.07 mm in their corners) it
    penetrates."""
    params = pr.params_cls()
    c = pr.clearance(params)
    probe = np.asarray(pr.probe_origin_mm(params), float)
    with bullet(gravity=False, ground=False) as cid:
        part, counter = _load_pair(pr, built, cid, probe)
        base0 = pb.getBasePositionAndOrientation(part, physicsClientId=cid)
        square = built[pr.part].facts.get("shape") == "square"
        for k in range(0, 8, 2 if square else 1):
            d = np.array([math.cos(k * math.pi / 4), math.sin(k * math.pi / 4), 0.0])
            for shift, should_touch in ((c - 0.05, False), (c + 0.1, True)):
                pos = np.asarray(base0[0]) + d * shift * MM
                pb.resetBasePositionAndOrientation(part, pos.tolist(), base0[1], physicsClientId=cid)
                gap = min_distance_mm(part, counter, cid)
                assert (gap < 0) == should_touch, f"direction {k}, shift {shift:.2f} mm: gap {gap:.3f} mm"


def _drop(pr, built, dx_mm: float, constrained: bool, steps: int = 480, disable_thread_stop=False,
          height_mm: float = 3.0):
    """Drop the part from ``height_mm`` above the counterpart's top, offset along x; return its final
    asset-frame origin (mm) and tilt (degrees)."""
    params = pr.params_cls()
    x, y, _ = pr.probe_origin_mm(params)
    start = np.array([x + dx_mm, y, pr.blocked_origin_z_mm(params) + height_mm])
    with bullet() as cid:
        part, counter = _load_pair(pr, built, cid, start, fixed_part=False)
        if disable_thread_stop:
            stop = assets.pybullet_link_index(counter, "thread_stop", cid)
            pb.setCollisionFilterPair(part, counter, -1, stop, 0, physicsClientId=cid)
        if constrained:  # held like a gripper would: free along z only
            pos, _ = pb.getBasePositionAndOrientation(part, physicsClientId=cid)
            pb.createConstraint(part, -1, -1, -1, pb.JOINT_PRISMATIC, [0, 0, 1], [0, 0, 0], pos,
                                physicsClientId=cid)
        for _ in range(steps):
            pb.stepSimulation(physicsClientId=cid)
        pos, orn = pb.getBasePositionAndOrientation(part, physicsClientId=cid)
        origin, _ = assets.base_to_asset(built[pr.part], pos, orn)
        tilt = math.degrees(math.acos(min(1.0, abs(pb.getMatrixFromQuaternion(orn)[8]))))
    return np.asarray(origin) / MM, tilt


@pytest.mark.parametrize("pr", PAIRS, ids=PAIR_IDS)
def test_aligned_part_drops_in(pr, built):
    params = pr.params_cls()
    origin, tilt = _drop(pr, built, 0.0, constrained=False)
    target = np.asarray(pr.inserted_origin_mm(params))
    assert origin[2] == pytest.approx(target[2], abs=0.1)
    assert np.hypot(*(origin[:2] - target[:2])) <= pr.clearance(params) + 0.1
    assert tilt < 2.0


@pytest.mark.parametrize("pr", PAIRS, ids=PAIR_IDS)
def test_offset_beyond_clearance_does_not_go_in(pr, built):
    params = pr.params_cls()
    c = pr.clearance(params)
    # Released 0.5 mm above the top (arriving at 0.1 m/s): from 3 mm the 2 g ring, overlapping a
    # post's corner by 0.1 mm, can tunnel past it in one 240 Hz step (see BENCHMARKS.md).
    held, _ = _drop(pr, built, c + 0.1, constrained=True, height_mm=0.5)
    assert held[2] == pytest.approx(pr.blocked_origin_z_mm(params), abs=0.1)
    # Released, a part offset well past the clearance lands on the rim and never reaches the bottom.
    free, _ = _drop(pr, built, 3 * c + 1.0, constrained=False)
    assert free[2] > pr.inserted_origin_mm(params)[2] + 1.0


@pytest.mark.parametrize("pr", PAIRS, ids=PAIR_IDS)
def test_offset_within_clearance_goes_in(pr, built):
    params = pr.params_cls()
    origin, _ = _drop(pr, built, pr.clearance(params) - 0.1, constrained=True)
    assert origin[2] == pytest.approx(pr.inserted_origin_mm(params)[2], abs=0.1)


def test_bulb_seats_once_thread_stop_is_disabled(built):
    pr = next(p for p in PAIRS if p.part == "lightbulb")
    params = pr.params_cls()
    origin, tilt = _drop(pr, built, 0.0, constrained=False, disable_thread_stop=True)
    assert origin[2] == pytest.approx(built["bulb_socket"].facts["seated_origin_z_mm"], abs=0.1)
    assert built["bulb_socket"].facts["seated_origin_z_mm"] == params.socket_floor_mm
    assert tilt < 2.0


@pytest.mark.slow
@pytest.mark.parametrize("clearance", [0.2, 0.5])
def test_clearance_follows_parameter(clearance, cache_dir):
    """A non-default clearance is reproduced just as exactly (plug pair, rebuilt with new params)."""
    pr = next(p for p in PAIRS if p.part == "plug")
    params = dataclasses.replace(pr.params_cls(), clearance_mm=clearance)
    part = assets.build_asset("plug", params, cache_dir=cache_dir)
    counter = assets.build_asset("plug_socket", params, cache_dir=cache_dir)
    with bullet(gravity=False, ground=False) as cid:
        a = assets.load_pybullet(counter, (0, 0, 0), fixed_base=True, client=cid)
        b = assets.load_pybullet(part, np.asarray(pr.probe_origin_mm(params)) * MM, fixed_base=True, client=cid)
        assert min_distance_mm(a, b, cid) == pytest.approx(clearance, abs=TOL_MM)
