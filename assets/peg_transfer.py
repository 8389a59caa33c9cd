"""Peg-transfer board (FLS-style: two groups of posts on a base plate) and ring-shaped pegs.

Frames (millimetres, before the builder moves link frames to the centre of mass):

* ``peg_transfer_board``: origin at the centre of the base underside, +z up; the posts stand on the
  top face (z = ``board_height_mm``) in two groups (left: x < 0, right: x > 0), each a grid of
  ``post_rows`` x ``post_columns`` at ``post_pitch_mm``; their centres are listed in the meta
  (``post_centers_mm``, left group first).
* ``transfer_ring``: origin at the centre of the ring's underside, +z along its axis.

Collision is analytic: the plate is one box, each post one 32-gon prism (circumradius = post
radius), the ring ``ring_segments`` convex trapezoidal wedges around a regular polygonal bore of
apothem post radius + clearance (a loose fit: transfer rings slide freely).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import geometry as g
from .spec import (AssetGeometry, LinkGeometry, VisualPiece, check, check_int_range,
                   check_positive, rgba)

GENERATOR_VERSION = 1
POST_SEGMENTS = 32


@dataclass(frozen=True)
class PegTransferParams:
    """Board, posts and rings, millimetres and grams.

    Attributes:
        board_width_mm (x), board_depth_mm (y), board_height_mm (z): the base plate.
        group_offset_mm: x distance of each post group's centre from the board centre.
        post_rows (y), post_columns (x), post_pitch_mm: the grid of posts in each group.
        post_diameter_mm, post_height_mm: posts (height above the plate).
        ring_outer_diameter_mm, ring_height_mm: the ring peg.
        clearance_mm: radial gap between the ring bore and a post (> 0; default 1.0).
        ring_segments: convex wedges of the ring (sides of its bore polygon).
        board_mass_g, ring_mass_g: masses.
    """

    board_width_mm: float = 220.0
    board_depth_mm: float = 120.0
    board_height_mm: float = 10.0
    group_offset_mm: float = 60.0
    post_rows: int = 2
    post_columns: int = 3
    post_pitch_mm: float = 30.0
    post_diameter_mm: float = 5.0
    post_height_mm: float = 30.0
    ring_outer_diameter_mm: float = 16.0
    ring_height_mm: float = 6.0
    clearance_mm: float = 1.0
    ring_segments: int = 16
    board_mass_g: float = 600.0
    ring_mass_g: float = 2.0

    def __post_init__(self) -> None:
        check_positive(self, "board_width_mm", "board_depth_mm", "board_height_mm", "group_offset_mm",
                       "post_pitch_mm", "post_diameter_mm", "post_height_mm", "ring_outer_diameter_mm",
                       "ring_height_mm", "clearance_mm", "board_mass_g", "ring_mass_g")
        check_int_range(self, "post_rows", 1, 6)
        check_int_range(self, "post_columns", 1, 6)
        check_int_range(self, "ring_segments", 8, 64)
        bore = self.post_diameter_mm / 2 + self.clearance_mm
        check(self, "clearance_mm", self.clearance_mm <= self.post_diameter_mm,
              "must not exceed post_diameter_mm")
        check(self, "ring_outer_diameter_mm",
              self.ring_outer_diameter_mm / 2 >= bore / math.cos(math.pi / self.ring_segments) + 1.5,
              f"must leave a ring wall of at least 1.5 mm around the bore (radius {bore:.2f} mm)")
        check(self, "post_pitch_mm", self.post_pitch_mm >= self.ring_outer_diameter_mm + 2.0,
              "must exceed the ring diameter by 2 mm so that rings on neighbouring posts do not touch")
        half_w = self.group_offset_mm + (self.post_columns - 1) * self.post_pitch_mm / 2
        check(self, "board_width_mm", self.board_width_mm / 2 >= half_w + self.ring_outer_diameter_mm / 2 + 2,
              "is too small for the post groups (and rings on them)")
        check(self, "group_offset_mm",
              self.group_offset_mm - (self.post_columns - 1) * self.post_pitch_mm / 2 >= self.post_pitch_mm / 2,
              "puts the two post groups closer than one post pitch")
        half_d = (self.post_rows - 1) * self.post_pitch_mm / 2
        check(self, "board_depth_mm", self.board_depth_mm / 2 >= half_d + self.ring_outer_diameter_mm / 2 + 2,
              "is too small for the post rows (and rings on them)")
        check(self, "post_height_mm", self.post_height_mm > 2 * self.ring_height_mm,
              "must exceed twice ring_height_mm")

    def post_centers(self) -> list[tuple[float, float]]:
        cols = (np.arange(self.post_columns) - (self.post_columns - 1) / 2) * self.post_pitch_mm
        rows = (np.arange(self.post_rows) - (self.post_rows - 1) / 2) * self.post_pitch_mm
        out = []
        for side in (-1.0, 1.0):
            for y in rows:
                for x in cols:
                    out.append((float(side * self.group_offset_mm + x), float(y)))
        return out


def post_hull(p: PegTransferParams, center: tuple[float, float]):
    h0 = p.board_height_mm
    return g.prism(g.regular_polygon(POST_SEGMENTS, p.post_diameter_mm / 2, 0.0, center), h0,
                   h0 + p.post_height_mm)


def ring_hulls(p: PegTransferParams) -> list:
    n = p.ring_segments
    inner = g.polygon_by_apothem(n, p.post_diameter_mm / 2 + p.clearance_mm, 0.0)
    outer = g.regular_polygon(n, p.ring_outer_diameter_mm / 2, math.pi / n)
    return g.annulus_wedges(inner, outer, 0.0, p.ring_height_mm)


def generate_board(p: PegTransferParams) -> AssetGeometry:
    w, d, h = p.board_width_mm, p.board_depth_mm, p.board_height_mm
    plate = g.box((-w / 2, -d / 2, 0.0), (w / 2, d / 2, h))
    posts = [post_hull(p, c) for c in p.post_centers()]
    post_mass = 1.5  # grams each; the rest of board_mass_g is the plate
    visuals = [VisualPiece("plate", plate, rgba("2f6b3a"), p.board_mass_g - post_mass * len(posts))]
    visuals += [VisualPiece(f"post{i}", m, rgba("e8e8e8"), post_mass) for i, m in enumerate(posts)]
    link = LinkGeometry("board", visuals, [plate] + posts,
                        decomposition=f"analytic: a box and {len(posts)} {POST_SEGMENTS}-gon post prisms")
    facts = {
        "frame": "origin at the centre of the plate underside, +z up",
        "top_z_mm": h,
        "post_top_z_mm": h + p.post_height_mm,
        "post_centers_mm": [list(c) for c in p.post_centers()],
        "post_radius_mm": p.post_diameter_mm / 2,
        "post_segments": POST_SEGMENTS,
        "counterpart": "transfer_ring",
        "clearance_mm": p.clearance_mm,
    }
    return AssetGeometry([link], facts, (w, d, h + p.post_height_mm), frame_doc=facts["frame"])


def generate_ring(p: PegTransferParams) -> AssetGeometry:
    r_in = p.post_diameter_mm / 2 + p.clearance_mm
    r_out = p.ring_outer_diameter_mm / 2
    hgt = p.ring_height_mm
    fillet = min(0.6, 0.2 * hgt, 0.2 * (r_out - r_in))
    k = 5  # samples per rounded corner
    loop = []
    # Rounded-rectangle cross-section (r, z), counter-clockwise; the flats stay at r_in, r_out, 0, hgt.
    corners = [((r_out - fillet, fillet), -math.pi / 2), ((r_out - fillet, hgt - fillet), 0.0),
               ((r_in + fillet, hgt - fillet), math.pi / 2), ((r_in + fillet, fillet), math.pi)]
    for (cr, cz), a0 in corners:
        for a in np.linspace(a0, a0 + math.pi / 2, k):
            loop.append((cr + fillet * math.cos(a), cz + fillet * math.sin(a)))
    visual = g.revolve(np.array(loop), 64)
    hulls = ring_hulls(p)
    link = LinkGeometry("ring", [VisualPiece("ring", visual, rgba("e07020"), p.ring_mass_g)], hulls,
                        decomposition=f"analytic: {p.ring_segments} trapezoidal wedges around a "
                                      "polygonal bore of apothem post radius + clearance")
    facts = {
        "frame": "origin at the centre of the ring underside, +z along the axis",
        "bore_apothem_mm": r_in,
        "bore_segments": p.ring_segments,
        "outer_radius_mm": r_out,
        "counterpart": "peg_transfer_board",
        "clearance_mm": p.clearance_mm,
        "clearance_max_mm": r_in / math.cos(math.pi / p.ring_segments) - p.post_diameter_mm / 2,
        "axis": [0.0, 0.0, 1.0],
    }
    dd = p.ring_outer_diameter_mm
    return AssetGeometry([link], facts, (dd, dd, hgt), frame_doc=facts["frame"])


def board_hull_bounds(p: PegTransferParams) -> tuple[int, int]:
    n = 1 + 2 * p.post_rows * p.post_columns
    return (n, n)


def ring_hull_bounds(p: PegTransferParams) -> tuple[int, int]:
    return (p.ring_segments, p.ring_segments)
