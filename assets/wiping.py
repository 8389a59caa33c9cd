"""Plate and wiping tool for the plate-wiping task.

Frames (millimetres, before the builder moves link frames to the centre of mass):

* ``plate``: origin at the centre of the plate underside, +z up; the flat well (the surface to be
  wiped) is the disc of radius ``well_diameter_mm / 2`` at z = ``thickness_mm``.
* ``wiping_tool``: origin at the centre of the pad's wiping face (its underside), +z up through the
  handle; the pad's long side is along x.

Collision: the plate is analytic (a flat well prism plus ``rim_segments`` convex rim segments):
CoACD's concavity tolerance on a 220 mm dish would fill the well by millimetres, and a wiping
task must press on the true surface. The tool's pad is one analytic convex prism (flat, exact wiping
face); its knob handle (revolved, with a concave neck) is decomposed by CoACD.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import geometry as g
from .spec import (AssetGeometry, CoacdJob, CoacdSettings, LinkGeometry, VisualPiece, check,
                   check_int_range, check_positive, rgba)

GENERATOR_VERSION = 1


@dataclass(frozen=True)
class PlateParams:
    """Dinner plate, millimetres and grams.

    Attributes:
        diameter_mm: outer diameter.
        well_diameter_mm: diameter of the flat well (the wiping surface).
        thickness_mm: thickness of the well floor (its top is the wiping surface).
        rim_height_mm: height of the rim's top edge above the underside.
        rim_thickness_mm: vertical thickness of the sloped rim.
        rim_segments: convex segments of the rim (and sides of the well polygon).
        mass_g: mass.
    """

    diameter_mm: float = 220.0
    well_diameter_mm: float = 150.0
    thickness_mm: float = 5.0
    rim_height_mm: float = 18.0
    rim_thickness_mm: float = 4.0
    rim_segments: int = 32
    mass_g: float = 450.0

    def __post_init__(self) -> None:
        check_positive(self, "diameter_mm", "well_diameter_mm", "thickness_mm", "rim_height_mm",
                       "rim_thickness_mm", "mass_g")
        check_int_range(self, "rim_segments", 8, 128)
        check(self, "well_diameter_mm", self.well_diameter_mm <= self.diameter_mm - 20.0,
              "must be at least 20 mm smaller than diameter_mm (room for the rim)")
        check(self, "rim_thickness_mm", self.rim_thickness_mm <= self.thickness_mm + 2.0,
              "must not exceed thickness_mm + 2")
        check(self, "rim_height_mm", self.rim_height_mm >= self.thickness_mm + self.rim_thickness_mm,
              "must be at least thickness_mm + rim_thickness_mm (the rim rises from the well)")


@dataclass(frozen=True)
class WipingToolParams:
    """Sponge-pad wiping tool with a knob handle, millimetres and grams.

    Attributes:
        pad_length_mm (x), pad_width_mm (y), pad_height_mm (z): the pad (rounded rectangle).
        pad_corner_exponent: superellipse exponent of the pad outline (2: ellipse; large: box).
        neck_diameter_mm, knob_diameter_mm, handle_height_mm: the knob handle on top of the pad.
        mass_g: mass (pad and handle share it by volume).
        coacd_threshold, coacd_max_hulls: CoACD settings for the handle.
    """

    pad_length_mm: float = 70.0
    pad_width_mm: float = 45.0
    pad_height_mm: float = 20.0
    pad_corner_exponent: float = 6.0
    neck_diameter_mm: float = 14.0
    knob_diameter_mm: float = 30.0
    handle_height_mm: float = 45.0
    mass_g: float = 60.0
    coacd_threshold: float = 0.04
    coacd_max_hulls: int = 6

    def __post_init__(self) -> None:
        check_positive(self, "pad_length_mm", "pad_width_mm", "pad_height_mm", "pad_corner_exponent",
                       "neck_diameter_mm", "knob_diameter_mm", "handle_height_mm", "mass_g",
                       "coacd_threshold")
        check_int_range(self, "coacd_max_hulls", 1, 64)
        check(self, "pad_corner_exponent", self.pad_corner_exponent >= 2.0, "must be >= 2 (convex pad)")
        check(self, "knob_diameter_mm", self.knob_diameter_mm > self.neck_diameter_mm,
              "must exceed neck_diameter_mm")
        check(self, "knob_diameter_mm", self.knob_diameter_mm + 4.0 <= min(self.pad_length_mm, self.pad_width_mm),
              "must be at least 4 mm smaller than the pad")
        rk, rn = self.knob_diameter_mm / 2, self.neck_diameter_mm / 2
        need = rk + math.sqrt(rk ** 2 - rn ** 2) + 6.0
        check(self, "handle_height_mm", self.handle_height_mm >= need,
              f"must be at least {need:.1f} mm (knob plus a 6 mm neck)")


def _plate_profile(p: PlateParams) -> np.ndarray:
    rw, ro = p.well_diameter_mm / 2, p.diameter_mm / 2
    t, h, rt = p.thickness_mm, p.rim_height_mm, p.rim_thickness_mm
    return np.array([[0.0, 0.0], [rw, 0.0], [ro, h - rt], [ro, h], [rw, t], [0.0, t]])


def generate_plate(p: PlateParams) -> AssetGeometry:
    rw, ro = p.well_diameter_mm / 2, p.diameter_mm / 2
    t, h, rt = p.thickness_mm, p.rim_height_mm, p.rim_thickness_mm
    n = p.rim_segments
    visual = g.revolve(_plate_profile(p), max(96, n), theta0=0.0)
    ang = np.arange(n) * 2 * math.pi / n
    well = g.regular_polygon(n, rw)
    hulls = [g.prism(well, 0.0, t)]
    for i in range(n):
        a0, a1 = ang[i], ang[(i + 1) % n]
        pts = []
        for a in (a0, a1):
            c, s = math.cos(a), math.sin(a)
            for r, z in ((rw, 0.0), (rw, t), (ro, h - rt), (ro, h)):
                pts.append((r * c, r * s, z))
        hulls.append(g.convex_hull(np.array(pts)))
    link = LinkGeometry(
        "plate", [VisualPiece("plate", visual, rgba("f5f5f0"), p.mass_g)], hulls,
        decomposition=f"analytic: a flat {n}-gon well prism and {n} convex rim segments (CoACD would "
                      "fill the well)")
    facts = {
        "frame": "origin at the centre of the plate underside, +z up",
        "wipe_surface_z_mm": t,
        "wipe_surface_radius_mm": rw,
        "wipe_surface_collision": f"regular {n}-gon of circumradius {rw} mm",
        "rim_top_z_mm": h,
    }
    return AssetGeometry([link], facts, (p.diameter_mm, p.diameter_mm, h), frame_doc=facts["frame"])


def _knob_profile(p: WipingToolParams, n_pts: int = 36) -> np.ndarray:
    z0 = p.pad_height_mm
    rn, rk = p.neck_diameter_mm / 2, p.knob_diameter_mm / 2
    hh = p.handle_height_mm
    foot = min(rk, rn + 6.0)  # flared foot where the handle meets the pad
    u = np.linspace(0.0, 1.0, n_pts)
    zc = z0 + hh - rk  # knob sphere centre
    pts = [[0.0, z0], [foot, z0]]
    # Foot flaring into the neck (quarter-cosine), neck rising to the knob.
    z_join = zc - math.sqrt(max(rk ** 2 - rn ** 2, 0.0))
    zn = z0 + min(8.0, 0.5 * (z_join - z0))
    for uu in u[1:]:
        pts.append([rn + (foot - rn) * (1 - math.sin(uu * math.pi / 2)), z0 + uu * (zn - z0)])
    for uu in np.linspace(0, 1, 6)[1:-1]:
        pts.append([rn, zn + uu * (z_join - zn)])
    a0 = -math.asin(min(1.0, math.sqrt(max(rk ** 2 - rn ** 2, 0.0)) / rk))
    for a in np.linspace(a0, math.pi / 2, n_pts)[:-1]:
        pts.append([rk * math.cos(a), zc + rk * math.sin(a)])
    pts.append([0.0, z0 + hh])
    return np.array(pts)


def generate_tool(p: WipingToolParams) -> AssetGeometry:
    outline = g.superellipse(p.pad_length_mm / 2, p.pad_width_mm / 2, p.pad_corner_exponent, 64)
    pad = g.prism(outline, 0.0, p.pad_height_mm)
    knob = g.revolve(_knob_profile(p), 64)
    coarse = g.revolve(_knob_profile(p, 16), 32)
    vol = pad.volume + knob.volume
    visuals = [VisualPiece("pad", pad, rgba("f0c030"), p.mass_g * pad.volume / vol),
               VisualPiece("handle", knob, rgba("2050a0"), p.mass_g * knob.volume / vol)]
    settings = CoacdSettings(threshold=p.coacd_threshold, max_convex_hull=p.coacd_max_hulls)
    link = LinkGeometry(
        "tool", visuals, [pad], [CoacdJob("handle", coarse, settings)],
        decomposition="pad: one analytic convex prism (exact flat wiping face); handle: CoACD "
                      "(revolved knob with a concave neck)")
    facts = {
        "frame": "origin at the centre of the pad's wiping face, +z up through the handle",
        "wipe_face_z_mm": 0.0,
        "wipe_face_size_mm": [p.pad_length_mm, p.pad_width_mm],
        "handle_top_z_mm": p.pad_height_mm + p.handle_height_mm,
        "grasp_point_mm": [0.0, 0.0, p.pad_height_mm + p.handle_height_mm - p.knob_diameter_mm / 2],
    }
    ext = (p.pad_length_mm, p.pad_width_mm, p.pad_height_mm + p.handle_height_mm)
    return AssetGeometry([link], facts, ext, frame_doc=facts["frame"])


def plate_hull_bounds(p: PlateParams) -> tuple[int, int]:
    return (p.rim_segments + 1, p.rim_segments + 1)


def tool_hull_bounds(p: WipingToolParams) -> tuple[int, int]:
    return (2, 1 + p.coacd_max_hulls)
