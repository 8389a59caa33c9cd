"""Round and square pegs and their hole board.

Frames (millimetres, before the builder moves link frames to the centre of mass):

* ``peg_round`` / ``peg_square``: origin at the centre of the peg's bottom face, +z along the peg
  axis; the square peg's sides are parallel to x and y.
* ``hole_board``: origin at the centre of the board underside, +z up, top face at
  ``board_height_mm``; the round hole is centred at (-hole_spacing/2, 0), the square hole at
  (+hole_spacing/2, 0), both blind, ``hole_depth_mm`` deep, the square hole's sides parallel to x, y.

Collision is analytic throughout (CoACD would close a 0.4 mm gap): the round peg is a 64-gon prism
(circumradius = peg radius), the square peg a box, and the board is two cells each cut around its
hole by convex wedges (``round_hole_segments`` for the round hole, 4 for the square one) over a slab.
The round hole is a regular polygon whose apothem is peg radius + clearance, so the smallest gap is
exactly the clearance and the largest exceeds it by apothem * (1/cos(pi/n) - 1) (in the meta).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import geometry as g
from .spec import (AssetGeometry, LinkGeometry, VisualPiece, check, check_int_range,
                   check_positive, rgba)

GENERATOR_VERSION = 1
PEG_SEGMENTS = 64


@dataclass(frozen=True)
class PegParams:
    """Pegs and hole board, millimetres and grams.

    Attributes:
        round_diameter_mm: diameter of the round peg.
        square_side_mm: side of the square peg.
        peg_length_mm: length of both pegs.
        clearance_mm: radial gap (round) / gap per side (square) between peg and hole (> 0;
            default 0.4).
        hole_depth_mm: depth of both blind holes.
        board_width_mm (x), board_depth_mm (y), board_height_mm (z): the board.
        hole_spacing_mm: distance between the two hole centres along x.
        round_hole_segments: sides of the round hole polygon (= its convex wedges).
        peg_mass_g, board_mass_g: masses.
    """

    round_diameter_mm: float = 12.0
    square_side_mm: float = 12.0
    peg_length_mm: float = 40.0
    clearance_mm: float = 0.4
    hole_depth_mm: float = 20.0
    board_width_mm: float = 120.0
    board_depth_mm: float = 60.0
    board_height_mm: float = 25.0
    hole_spacing_mm: float = 50.0
    round_hole_segments: int = 32
    peg_mass_g: float = 25.0
    board_mass_g: float = 500.0

    def __post_init__(self) -> None:
        check_positive(self, "round_diameter_mm", "square_side_mm", "peg_length_mm", "clearance_mm",
                       "hole_depth_mm", "board_width_mm", "board_depth_mm", "board_height_mm",
                       "hole_spacing_mm", "peg_mass_g", "board_mass_g")
        check_int_range(self, "round_hole_segments", 8, 128)
        size = max(self.round_diameter_mm, self.square_side_mm * math.sqrt(2))
        check(self, "clearance_mm", self.clearance_mm <= 0.2 * min(self.round_diameter_mm, self.square_side_mm),
              "must be at most a fifth of the peg size")
        check(self, "hole_depth_mm", self.hole_depth_mm <= self.board_height_mm - 2.0,
              "must leave a board floor of at least 2 mm under the holes")
        check(self, "peg_length_mm", self.peg_length_mm > self.hole_depth_mm,
              "must exceed hole_depth_mm so that an inserted peg can be grasped")
        hole = size + 2 * self.clearance_mm
        check(self, "hole_spacing_mm", self.hole_spacing_mm >= hole + 4.0,
              f"must exceed the hole size ({hole:.1f} mm) by 4 mm, or the holes merge")
        check(self, "board_width_mm", self.board_width_mm >= self.hole_spacing_mm + hole + 8.0,
              "must leave 4 mm of board outside both holes")
        check(self, "board_depth_mm", self.board_depth_mm >= hole + 8.0,
              "must leave 4 mm of board beside the holes")

    @property
    def round_center(self) -> tuple[float, float]:
        return (-self.hole_spacing_mm / 2, 0.0)

    @property
    def square_center(self) -> tuple[float, float]:
        return (self.hole_spacing_mm / 2, 0.0)


def _peg_facts(p: PegParams, shape: str) -> dict:
    return {
        "frame": "origin at the centre of the peg bottom, +z along the axis",
        "shape": shape,
        "counterpart": "hole_board",
        "clearance_mm": p.clearance_mm,
        "insertion_depth_mm": p.hole_depth_mm,
        "axis": [0.0, 0.0, 1.0],
    }


def round_peg_hull(p: PegParams):
    return g.prism(g.regular_polygon(PEG_SEGMENTS, p.round_diameter_mm / 2), 0.0, p.peg_length_mm)


def square_peg_hull(p: PegParams):
    s = p.square_side_mm / 2
    return g.box((-s, -s, 0.0), (s, s, p.peg_length_mm))


def generate_round(p: PegParams) -> AssetGeometry:
    hull = round_peg_hull(p)
    link = LinkGeometry("peg", [VisualPiece("peg", hull, rgba("d04030"), p.peg_mass_g)], [hull],
                        decomposition=f"analytic: one {PEG_SEGMENTS}-gon prism (convex)")
    facts = _peg_facts(p, "round") | {"radius_mm": p.round_diameter_mm / 2, "segments": PEG_SEGMENTS}
    d = p.round_diameter_mm
    return AssetGeometry([link], facts, (d, d, p.peg_length_mm), frame_doc=facts["frame"])


def generate_square(p: PegParams) -> AssetGeometry:
    hull = square_peg_hull(p)
    link = LinkGeometry("peg", [VisualPiece("peg", hull, rgba("3060d0"), p.peg_mass_g)], [hull],
                        decomposition="analytic: one box (convex)")
    facts = _peg_facts(p, "square") | {"side_mm": p.square_side_mm}
    s = p.square_side_mm
    return AssetGeometry([link], facts, (s, s, p.peg_length_mm), frame_doc=facts["frame"])


def generate_board(p: PegParams) -> AssetGeometry:
    w, d, h = p.board_width_mm, p.board_depth_mm, p.board_height_mm
    z_floor = h - p.hole_depth_mm
    hulls = [g.box((-w / 2, -d / 2, 0.0), (w / 2, d / 2, z_floor))]
    rc, sc = p.round_center, p.square_center
    n = p.round_hole_segments
    round_apothem = p.round_diameter_mm / 2 + p.clearance_mm
    round_hole = g.polygon_by_apothem(n, round_apothem, 0.0, rc)
    hulls += g.hole_cell_wedges((-w / 2, -d / 2), (0.0, d / 2), rc, round_hole, z_floor, h)
    sq_half = p.square_side_mm / 2 + p.clearance_mm
    square_hole = g.polygon_by_apothem(4, sq_half, 0.0, sc)
    hulls += g.hole_cell_wedges((0.0, -d / 2), (w / 2, d / 2), sc, square_hole, z_floor, h)
    visual = g.concatenate(hulls)
    link = LinkGeometry(
        "board", [VisualPiece("board", visual, rgba("c8a878"), p.board_mass_g)], list(hulls),
        decomposition=f"analytic: {n} wedges around the round hole, 4 around the square hole, a slab")
    facts = {
        "frame": "origin at the centre of the board underside, +z up",
        "top_z_mm": h,
        "hole_depth_mm": p.hole_depth_mm,
        "round_hole_center_mm": list(rc),
        "round_hole_apothem_mm": round_apothem,
        "round_hole_segments": n,
        "square_hole_center_mm": list(sc),
        "square_hole_half_side_mm": sq_half,
        "counterpart": ["peg_round", "peg_square"],
        "clearance_mm": p.clearance_mm,
        "clearance_max_mm": round_apothem / math.cos(math.pi / n) - p.round_diameter_mm / 2,
    }
    return AssetGeometry([link], facts, (w, d, h), frame_doc=facts["frame"])


def peg_hull_bounds(p: PegParams) -> tuple[int, int]:
    return (1, 1)


def board_hull_bounds(p: PegParams) -> tuple[int, int]:
    n = p.round_hole_segments + 4 + 1
    return (n, n)
