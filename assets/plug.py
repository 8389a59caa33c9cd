"""Two-pin power plug (Europlug-like, CEE 7/16 proportions) and its socket block.

Frames (millimetres, before the builder moves link frames to the centre of mass):

* ``plug``: origin at the centre of the plug face the pins stand on; the pins point along -z (the
  insertion direction), the body extends along +z, pins at x = +-pin_spacing/2.
* ``plug_socket``: origin at the centre of the block's underside, +z up; the face is at
  ``face_z_mm``; the pin holes (blind, ``hole_depth_mm`` deep) are at x = +-pin_spacing/2, y = 0.
  Fully inserted, the plug face lies on the socket face: plug origin at (0, 0, face_z_mm).

Collision: the plug body (a lofted, waisted grip: concave) is decomposed by CoACD; the pins and the
cable boss are analytic prisms (64-gon pins: exact radius). The socket block is analytic: each pin
hole is a regular ``hole_segments``-gon of apothem pin radius + clearance, cut out of its half of
the block by convex wedges, over a solid slab.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import geometry as g
from .spec import (AssetGeometry, CoacdJob, CoacdSettings, LinkGeometry, VisualPiece, check,
                   check_int_range, check_positive, rgba)

GENERATOR_VERSION = 1
PIN_SEGMENTS = 64


@dataclass(frozen=True)
class PlugParams:
    """Plug and socket, millimetres and grams.

    Attributes:
        pin_diameter_mm, pin_length_mm, pin_spacing_mm: the two round pins (Europlug: 4.0, 19,
            19 centre to centre; real pins converge slightly, these are parallel and flat-ended).
        body_width_mm (x), body_thickness_mm (y), body_height_mm (z): the plug body's envelope.
        grip_waist: the body's cross-section at mid-height relative to its ends (< 1: a grip).
        boss_diameter_mm, boss_length_mm: cable strain relief on top of the body.
        clearance_mm: radial gap between a pin and its hole (default 0.3, must be > 0).
        socket_width_mm (x), socket_depth_mm (y), socket_height_mm (z): the socket block.
        hole_depth_extra_mm: hole depth beyond the pin length.
        hole_segments: sides of each hole polygon (convex wedges per hole).
        plug_mass_g, socket_mass_g: masses.
        coacd_threshold, coacd_max_hulls: CoACD settings for the body.
    """

    pin_diameter_mm: float = 4.0
    pin_length_mm: float = 19.0
    pin_spacing_mm: float = 19.0
    body_width_mm: float = 34.0
    body_thickness_mm: float = 18.0
    body_height_mm: float = 28.0
    grip_waist: float = 0.82
    boss_diameter_mm: float = 9.0
    boss_length_mm: float = 10.0
    clearance_mm: float = 0.3
    socket_width_mm: float = 60.0
    socket_depth_mm: float = 45.0
    socket_height_mm: float = 30.0
    hole_depth_extra_mm: float = 3.0
    hole_segments: int = 24
    plug_mass_g: float = 40.0
    socket_mass_g: float = 300.0
    coacd_threshold: float = 0.03
    coacd_max_hulls: int = 10

    def __post_init__(self) -> None:
        check_positive(self, "pin_diameter_mm", "pin_length_mm", "pin_spacing_mm", "body_width_mm",
                       "body_thickness_mm", "body_height_mm", "grip_waist", "boss_diameter_mm",
                       "boss_length_mm", "clearance_mm", "socket_width_mm", "socket_depth_mm",
                       "socket_height_mm", "hole_depth_extra_mm", "plug_mass_g", "socket_mass_g",
                       "coacd_threshold")
        check_int_range(self, "hole_segments", 8, 128)
        check_int_range(self, "coacd_max_hulls", 1, 64)
        check(self, "grip_waist", 0.5 <= self.grip_waist <= 1.0, "must be in [0.5, 1]")
        hole_d = self.pin_diameter_mm + 2 * self.clearance_mm
        check(self, "clearance_mm", self.clearance_mm <= 0.25 * self.pin_diameter_mm,
              "must be at most a quarter of pin_diameter_mm")
        check(self, "pin_spacing_mm", self.pin_spacing_mm > hole_d + 2.0,
              "must exceed the hole diameter by 2 mm, or the holes merge")
        check(self, "body_width_mm", self.body_width_mm * self.grip_waist > self.pin_spacing_mm + self.pin_diameter_mm,
              "(times grip_waist) must cover both pins")
        check(self, "body_thickness_mm", self.body_thickness_mm * self.grip_waist > self.pin_diameter_mm + 2.0,
              "(times grip_waist) must exceed the pin diameter by 2 mm")
        check(self, "boss_diameter_mm", self.boss_diameter_mm < self.body_thickness_mm * self.grip_waist,
              "must be smaller than the body thickness")
        check(self, "socket_width_mm", self.socket_width_mm > self.pin_spacing_mm + hole_d + 6.0,
              "must leave 3 mm of wall beside each hole")
        check(self, "socket_depth_mm", self.socket_depth_mm > hole_d + 6.0,
              "must leave 3 mm of wall beside each hole")
        check(self, "socket_height_mm", self.socket_height_mm > self.hole_depth_mm + 3.0,
              f"must exceed the hole depth ({self.hole_depth_mm:.1f} mm) by 3 mm")

    @property
    def hole_depth_mm(self) -> float:
        return self.pin_length_mm + self.hole_depth_extra_mm

    @property
    def face_z_mm(self) -> float:
        return self.socket_height_mm


def _body(p: PlugParams, n: int = 64, rows: int = 24):
    zs = np.linspace(0.0, p.body_height_mm, rows)
    u = zs / p.body_height_mm
    scale = 1.0 - (1.0 - p.grip_waist) * np.sin(math.pi * u) ** 2
    # Slight taper toward the top and rounded vertical edges (superellipse exponent 3.5).
    sections = [g.superellipse(0.5 * p.body_width_mm * s * (1 - 0.08 * uu),
                               0.5 * p.body_thickness_mm * s, 3.5, n) for s, uu in zip(scale, u)]
    return g.loft(sections, zs)


def pin_centers(p: PlugParams) -> list[tuple[float, float]]:
    return [(-p.pin_spacing_mm / 2, 0.0), (p.pin_spacing_mm / 2, 0.0)]


def pin_hulls(p: PlugParams) -> list:
    r = p.pin_diameter_mm / 2
    return [g.prism(g.regular_polygon(PIN_SEGMENTS, r, 0.0, c), -p.pin_length_mm, 0.0)
            for c in pin_centers(p)]


def generate_plug(p: PlugParams) -> AssetGeometry:
    body = _body(p)
    pins = pin_hulls(p)
    z_top = p.body_height_mm
    boss = g.prism(g.regular_polygon(32, p.boss_diameter_mm / 2), z_top, z_top + p.boss_length_mm)
    pin_vol = sum(m.volume for m in pins)
    plastic_vol = body.volume + boss.volume
    # Brass pins are denser than the plastic: give them 8.5 / 1.2 the plastic's density.
    rho = p.plug_mass_g / (plastic_vol + pin_vol * 8.5 / 1.2)
    visuals = [VisualPiece("body", body, rgba("f4f4f0"), rho * body.volume),
               VisualPiece("boss", boss, rgba("303030"), rho * boss.volume)]
    visuals += [VisualPiece(f"pin{i}", m, rgba("c8a050"), rho * m.volume * 8.5 / 1.2)
                for i, m in enumerate(pins)]
    settings = CoacdSettings(threshold=p.coacd_threshold, max_convex_hull=p.coacd_max_hulls)
    coarse = _body(p, n=40, rows=14)
    link = LinkGeometry(
        "plug", visuals, pins + [boss], [CoacdJob("body", coarse, settings)],
        decomposition="body: CoACD (waisted grip, concave); pins and cable boss: analytic prisms "
                      "(exact pin radius for the clearance)")
    facts = {
        "frame": "origin at the centre of the pin face; pins point along -z",
        "pin_centers_mm": [list(c) for c in pin_centers(p)],
        "pin_radius_mm": p.pin_diameter_mm / 2,
        "pin_length_mm": p.pin_length_mm,
        "pin_collision_segments": PIN_SEGMENTS,
        "insertion_depth_mm": p.pin_length_mm,
        "counterpart": "plug_socket",
        "clearance_mm": p.clearance_mm,
        "axis": [0.0, 0.0, -1.0],
    }
    ext = (p.body_width_mm, p.body_thickness_mm, p.pin_length_mm + p.body_height_mm + p.boss_length_mm)
    return AssetGeometry([link], facts, ext, frame_doc=facts["frame"])


def generate_socket(p: PlugParams) -> AssetGeometry:
    w, d, h = p.socket_width_mm, p.socket_depth_mm, p.socket_height_mm
    z_floor = h - p.hole_depth_mm
    apothem = p.pin_diameter_mm / 2 + p.clearance_mm
    hulls = [g.box((-w / 2, -d / 2, 0.0), (w / 2, d / 2, z_floor))]
    cells = [((-w / 2, -d / 2), (0.0, d / 2)), ((0.0, -d / 2), (w / 2, d / 2))]
    for (lo, hi), c in zip(cells, pin_centers(p)):
        hole = g.polygon_by_apothem(p.hole_segments, apothem, 0.0, c)
        hulls += g.hole_cell_wedges(lo, hi, c, hole, z_floor, h)
    visual = g.concatenate(hulls)
    link = LinkGeometry(
        "socket", [VisualPiece("block", visual, rgba("fafaf7"), p.socket_mass_g)], list(hulls),
        decomposition=f"analytic: per pin hole {p.hole_segments} convex wedges around a regular "
                      f"polygon of apothem pin radius + clearance, over a slab")
    facts = {
        "frame": "origin at the centre of the block underside, +z up",
        "face_z_mm": h,
        "hole_centers_mm": [list(c) for c in pin_centers(p)],
        "hole_apothem_mm": apothem,
        "hole_depth_mm": p.hole_depth_mm,
        "hole_segments": p.hole_segments,
        "inserted_plug_origin_mm": [0.0, 0.0, h],
        "counterpart": "plug",
        "clearance_mm": p.clearance_mm,
        "clearance_max_mm": apothem / math.cos(math.pi / p.hole_segments) - p.pin_diameter_mm / 2,
    }
    return AssetGeometry([link], facts, (w, d, h), frame_doc=facts["frame"])


def plug_hull_bounds(p: PlugParams) -> tuple[int, int]:
    return (4, 3 + p.coacd_max_hulls)


def socket_hull_bounds(p: PlugParams) -> tuple[int, int]:
    n = 2 * p.hole_segments + 1
    return (n, n)
