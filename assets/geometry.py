"""Watertight mesh primitives built from explicit vertex/face arrays (millimetres).

Everything here is a pure function of its arguments and returns ``trimesh.Trimesh`` objects whose
faces wind outward. No boolean operations are needed (or available: trimesh's booleans need
manifold3d, which is not installed): every shape is a surface of revolution, a loft, an extrusion
or a convex hull, and composite objects are several closed shells that touch without overlapping.

Convex decompositions that must keep sub-millimetre features (holes, rings, sockets) are made here
analytically: ``hole_cell_wedges`` cuts a rectangular cell around a convex polygonal hole into
convex pieces whose union is exactly the cell minus the hole.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np
import trimesh

RadialOffset = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _orient_outward(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def revolve(
    profile_rz: np.ndarray,
    n_theta: int,
    radial_offset: RadialOffset | None = None,
    modulated: Sequence[bool] | None = None,
    theta0: float = 0.0,
) -> trimesh.Trimesh:
    """Revolve an (r, z) profile about the z axis into a closed mesh.

    Args:
        profile_rz: (M, 2) points. If the first and last points lie on the axis (r == 0) they become
            poles and the result is a solid of revolution; otherwise the profile is treated as a
            closed loop (last point joins the first) and the result is a ring (torus topology).
        n_theta: number of angular samples.
        radial_offset: optional f(theta, z) -> dr added to the radius of modulated profile points
            (used for helical threads: the surface is then no longer a surface of revolution).
        modulated: per profile point, whether ``radial_offset`` applies (default: all off-axis).
        theta0: angle of the first angular sample.

    Returns:
        A watertight, outward-wound ``trimesh.Trimesh``.
    """
    prof = np.asarray(profile_rz, dtype=float)
    if prof.ndim != 2 or prof.shape[1] != 2 or len(prof) < 3:
        raise ValueError("profile_rz must be an (M>=3, 2) array of (r, z)")
    poles = prof[0, 0] == 0.0 and prof[-1, 0] == 0.0
    ring = prof[1:-1] if poles else prof
    if np.any(ring[:, 0] <= 0):
        raise ValueError("profile points other than the two poles must have r > 0")
    mod = np.ones(len(prof), bool) if modulated is None else np.asarray(modulated, bool)
    mod_ring = mod[1:-1] if poles else mod
    theta = theta0 + np.arange(n_theta) * (2 * math.pi / n_theta)
    m = len(ring)
    r = np.repeat(ring[:, :1], n_theta, axis=1)  # (m, n)
    z = np.repeat(ring[:, 1:], n_theta, axis=1)
    if radial_offset is not None:
        th = np.broadcast_to(theta, (m, n_theta))
        dr = np.asarray(radial_offset(th, z), dtype=float)
        r = r + np.where(mod_ring[:, None], dr, 0.0)
        if np.any(r <= 0):
            raise ValueError("radial offset makes the radius non-positive")
    verts = np.stack([r * np.cos(theta), r * np.sin(theta), z], axis=-1).reshape(-1, 3)
    idx = np.arange(m * n_theta).reshape(m, n_theta)
    nxt = np.roll(idx, -1, axis=1)
    faces = []
    rows = m - 1 if poles else m
    for i in range(rows):
        j = (i + 1) % m
        a, b, c, d = idx[i], nxt[i], nxt[j], idx[j]
        faces.append(np.stack([a, b, c], 1))
        faces.append(np.stack([a, c, d], 1))
    if poles:
        p0 = len(verts)
        p1 = p0 + 1
        verts = np.vstack([verts, [0.0, 0.0, prof[0, 1]], [0.0, 0.0, prof[-1, 1]]])
        faces.append(np.stack([np.full(n_theta, p0), nxt[0], idx[0]], 1))
        faces.append(np.stack([np.full(n_theta, p1), idx[-1], nxt[-1]], 1))
    mesh = trimesh.Trimesh(verts, np.vstack(faces), process=False)
    return _orient_outward(mesh)


def loft(sections: Sequence[np.ndarray], z: Sequence[float]) -> trimesh.Trimesh:
    """Closed loft through star-shaped closed (K, 2) cross-sections at heights ``z``, capped by fans.

    All sections must have the same number of points K, ordered consistently (e.g. by angle).
    """
    secs = [np.asarray(s, float) for s in sections]
    k = len(secs[0])
    if any(len(s) != k for s in secs) or len(secs) != len(z) or len(secs) < 2:
        raise ValueError("loft needs >= 2 sections of equal length, one z per section")
    verts = np.vstack([np.column_stack([s, np.full(k, zz)]) for s, zz in zip(secs, z)])
    idx = np.arange(len(secs) * k).reshape(len(secs), k)
    nxt = np.roll(idx, -1, axis=1)
    faces = []
    for i in range(len(secs) - 1):
        a, b, c, d = idx[i], nxt[i], nxt[i + 1], idx[i + 1]
        faces += [np.stack([a, b, c], 1), np.stack([a, c, d], 1)]
    c0, c1 = len(verts), len(verts) + 1
    verts = np.vstack([verts, [*secs[0].mean(0), z[0]], [*secs[-1].mean(0), z[-1]]])
    faces.append(np.stack([np.full(k, c0), nxt[0], idx[0]], 1))
    faces.append(np.stack([np.full(k, c1), idx[-1], nxt[-1]], 1))
    return _orient_outward(trimesh.Trimesh(verts, np.vstack(faces), process=False))


def convex_hull(points: np.ndarray) -> trimesh.Trimesh:
    """Convex hull of a point set (qhull), outward-wound."""
    return _orient_outward(trimesh.convex.convex_hull(np.asarray(points, float)))


def prism(polygon_xy: np.ndarray, z0: float, z1: float) -> trimesh.Trimesh:
    """Extrude a convex polygon between heights z0 < z1 (convex hull of the two copies)."""
    poly = np.asarray(polygon_xy, float)
    pts = np.vstack([np.column_stack([poly, np.full(len(poly), z0)]),
                     np.column_stack([poly, np.full(len(poly), z1)])])
    return convex_hull(pts)


def box(lo: Sequence[float], hi: Sequence[float]) -> trimesh.Trimesh:
    """Axis-aligned box between corners lo and hi."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    ext = hi - lo
    m = trimesh.creation.box(extents=ext)
    m.apply_translation((lo + hi) / 2)
    return _orient_outward(m)


def regular_polygon(n: int, circumradius: float, phase: float = 0.0,
                    center: Sequence[float] = (0.0, 0.0)) -> np.ndarray:
    """(n, 2) vertices, counter-clockwise, first vertex at angle ``phase``."""
    a = phase + np.arange(n) * 2 * math.pi / n
    return np.column_stack([center[0] + circumradius * np.cos(a), center[1] + circumradius * np.sin(a)])


def polygon_by_apothem(n: int, apothem: float, face_phase: float = 0.0,
                       center: Sequence[float] = (0.0, 0.0)) -> np.ndarray:
    """Regular n-gon whose edge midpoints lie at distance ``apothem``; one edge midpoint at ``face_phase``."""
    return regular_polygon(n, apothem / math.cos(math.pi / n), face_phase + math.pi / n, center)


def _clip(poly: np.ndarray, keep: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """Sutherland-Hodgman clip of a convex polygon by a half-plane given as signed function >= 0."""
    out = []
    n = len(poly)
    s = keep(poly)
    for i in range(n):
        p, q = poly[i], poly[(i + 1) % n]
        sp, sq = s[i], s[(i + 1) % n]
        if sp >= 0:
            out.append(p)
        if (sp >= 0) != (sq >= 0):
            t = sp / (sp - sq)
            out.append(p + t * (q - p))
    return np.asarray(out)


def _cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def hole_cell_wedges(cell_lo: Sequence[float], cell_hi: Sequence[float], hole_center: Sequence[float],
                     hole_polygon: np.ndarray, z0: float, z1: float) -> list[trimesh.Trimesh]:
    """Convex pieces covering a rectangular cell minus a convex polygonal hole, between z0 and z1.

    For every hole edge (v_i, v_i+1) the piece is cell ∩ sector(center; v_i, v_i+1) ∩ outside(edge):
    an intersection of convex sets, hence convex. The pieces tile the cell exactly (no gaps, no
    overlaps), and each presents one flat face to the hole, so the hole is reproduced exactly.

    Args:
        cell_lo, cell_hi: (x, y) corners of the cell, which must contain the hole.
        hole_center: (x, y) point strictly inside the hole polygon.
        hole_polygon: (K, 2) convex polygon, counter-clockwise.
    """
    c = np.asarray(hole_center, float)
    hp = np.asarray(hole_polygon, float)
    (x0, y0), (x1, y1) = cell_lo, cell_hi
    if not (x0 < hp[:, 0].min() and hp[:, 0].max() < x1 and y0 < hp[:, 1].min() and hp[:, 1].max() < y1):
        raise ValueError("the hole polygon must lie strictly inside its cell")
    rect = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)
    pieces = []
    k = len(hp)
    for i in range(k):
        a, b = hp[i], hp[(i + 1) % k]
        poly = _clip(rect, lambda p, a=a: _cross2(a - c, p - c))      # left of ray c->a
        poly = _clip(poly, lambda p, b=b: _cross2(p - c, b - c))      # right of ray c->b
        poly = _clip(poly, lambda p, a=a, b=b: -_cross2(b - a, p - a))  # outside the edge a->b
        if len(poly) >= 3:
            pieces.append(prism(poly, z0, z1))
    return pieces


def annulus_wedges(inner: np.ndarray, outer: np.ndarray, z0: float, z1: float) -> list[trimesh.Trimesh]:
    """Convex trapezoidal prisms between matching inner and outer polygons (same vertex angles)."""
    k = len(inner)
    return [prism(np.array([inner[i], inner[(i + 1) % k], outer[(i + 1) % k], outer[i]]), z0, z1)
            for i in range(k)]


def superellipse(a: float, b: float, exponent: float, n: int, phase: float = 0.0) -> np.ndarray:
    """(n, 2) points of |x/a|^e + |y/b|^e = 1 (e = 2: ellipse; larger: boxier), counter-clockwise."""
    t = phase + np.arange(n) * 2 * math.pi / n
    c, s = np.cos(t), np.sin(t)
    p = 2.0 / exponent
    return np.column_stack([a * np.sign(c) * np.abs(c) ** p, b * np.sign(s) * np.abs(s) ** p])


def concatenate(meshes: Sequence[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Concatenate closed shells without merging their vertices (each shell stays closed)."""
    verts, faces, off = [], [], 0
    for m in meshes:
        verts.append(np.asarray(m.vertices))
        faces.append(np.asarray(m.faces) + off)
        off += len(m.vertices)
    return trimesh.Trimesh(np.vstack(verts), np.vstack(faces), process=False)
