"""E27 lightbulb (A60 glass on a threaded Edison base) and its lampholder socket.

Frames (millimetres, before the builder moves link frames to the centre of mass):

* ``lightbulb``: origin at the tip of the foot contact (the lowest point), +z along the bulb axis
  toward the glass top. The metal shell carries a right-handed helical thread of pitch
  25.4 / ``threads_per_inch`` (7 TPI -> 3.629 mm), a rounded (sinusoidal) Edison profile:
  ``r(theta, z) = R_major - depth/2 * (1 - cos(2 pi (z - z_thread - pitch * theta / 2 pi) / pitch))``.
* ``bulb_socket``: origin at the centre of the socket's underside, +z up; the mouth is at
  ``mouth_z_mm``. The visual bore carries the mating female thread (same pitch and hand, radial
  clearance ``socket_clearance_mm``), phased so that the bulb, seated with yaw 0 at
  ``seated_origin_z_mm``, interleaves exactly; along the screw path
  ``z = seated_origin_z_mm + pitch * yaw / 2 pi`` (yaw about +z, right-hand: turning
  counter-clockwise seen from above raises the bulb) the visual gap stays ``socket_clearance_mm``.

Collision (PyBullet has no helical joint; tasks couple a revolute and a prismatic joint once the
bulb is aligned):

* bulb: the glass is decomposed by CoACD (an organic shape with a concave neck); the threaded shell
  is one analytic 64-gon prism at the thread crest (CoACD would smear the 1 mm thread); foot contact
  and insulator are one analytic prism each.
* socket: an analytic bore of ``wall_segments`` convex wedges with apothem R_major + clearance
  (exact clearance to the shell prism), a floor, and a second link ``thread_stop``: an invisible
  ledge of 16 box primitives ``engagement_depth_mm`` below the mouth on which the shell's lower edge rests when the bulb
  is dropped in aligned. That is the state in which the thread engages; a task that screws the bulb
  in disables collisions between the bulb and ``thread_stop`` (``setCollisionFilterPair``) and
  drives the screw coupling down to the seat.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import geometry as g
from .spec import (AssetGeometry, Box, CoacdJob, CoacdSettings, LinkGeometry, VisualPiece, check,
                   check_int_range, check_positive, rgba)

GENERATOR_VERSION = 1
INCH_MM = 25.4
BULB_SEGMENTS = 64  # polygon of the shell's collision prism (circumradius = thread crest)
LEDGE_BOXES = 16


@dataclass(frozen=True)
class LightbulbParams:
    """E27 bulb and socket, millimetres and grams. Defaults: an A60 bulb on an E27 base.

    Attributes:
        bulb_diameter_mm: glass diameter (A60: 60).
        overall_length_mm: foot contact tip to glass top (A60: about 105).
        neck_diameter_mm: glass diameter where it meets the base; < thread minor diameter.
        base_major_diameter_mm: thread crest diameter of the shell (E27: about 26.5).
        thread_depth_mm: radial crest-to-root depth of the thread (E27: about 1.1).
        threads_per_inch: thread pitch in threads per inch (E26/E27: 7).
        thread_length_mm: axial length of the threaded shell.
        insulator_diameter_mm, insulator_height_mm: black glass insulator under the shell.
        contact_diameter_mm, contact_height_mm: the foot contact at the tip.
        socket_clearance_mm: radial gap between the shell crest and the socket bore (> 0,
            < thread_depth_mm so that the threads can still mesh).
        socket_outer_diameter_mm: outer diameter of the socket body.
        socket_floor_mm: thickness of the socket floor (the foot contact rests on it when seated).
        engagement_depth_mm: how deep the shell enters the mouth before the thread engages (the
            thread-stop ledge), at least a quarter pitch, less than the thread length.
        wall_segments: convex wedges forming the socket bore (the bore is a regular polygon with
            this many sides; more segments: rounder bore, more hulls).
        glass_mass_g, base_mass_g, socket_mass_g: masses (the shell, insulator and contact share
            ``base_mass_g`` by volume).
        coacd_threshold, coacd_max_hulls: CoACD settings for the glass.
    """

    bulb_diameter_mm: float = 60.0
    overall_length_mm: float = 105.0
    neck_diameter_mm: float = 22.0
    base_major_diameter_mm: float = 26.45
    thread_depth_mm: float = 1.1
    threads_per_inch: float = 7.0
    thread_length_mm: float = 20.0
    insulator_diameter_mm: float = 17.0
    insulator_height_mm: float = 3.0
    contact_diameter_mm: float = 8.0
    contact_height_mm: float = 1.5
    socket_clearance_mm: float = 0.4
    socket_outer_diameter_mm: float = 40.0
    socket_floor_mm: float = 4.0
    engagement_depth_mm: float = 4.0
    wall_segments: int = 32
    glass_mass_g: float = 18.0
    base_mass_g: float = 12.0
    socket_mass_g: float = 80.0
    coacd_threshold: float = 0.04
    coacd_max_hulls: int = 8
    visual_segments: int = 96
    thread_samples_per_pitch: int = 24

    def __post_init__(self) -> None:
        check_positive(self, "bulb_diameter_mm", "overall_length_mm", "neck_diameter_mm",
                       "base_major_diameter_mm", "thread_depth_mm", "threads_per_inch",
                       "thread_length_mm", "insulator_diameter_mm", "insulator_height_mm",
                       "contact_diameter_mm", "contact_height_mm", "socket_clearance_mm",
                       "socket_outer_diameter_mm", "socket_floor_mm", "engagement_depth_mm",
                       "glass_mass_g", "base_mass_g", "socket_mass_g", "coacd_threshold")
        check_int_range(self, "wall_segments", 8, 128)
        check_int_range(self, "coacd_max_hulls", 1, 64)
        check_int_range(self, "visual_segments", 16, 512)
        check_int_range(self, "thread_samples_per_pitch", 8, 128)
        minor = self.base_major_diameter_mm - 2 * self.thread_depth_mm
        check(self, "thread_depth_mm", minor > 0.5 * self.base_major_diameter_mm,
              "must be less than a quarter of base_major_diameter_mm")
        check(self, "neck_diameter_mm", self.neck_diameter_mm < minor,
              f"must be smaller than the thread minor diameter ({minor:.2f} mm)")
        check(self, "insulator_diameter_mm", self.insulator_diameter_mm < minor - 1.0,
              f"must be at least 1 mm smaller than the thread minor diameter ({minor:.2f} mm)")
        check(self, "contact_diameter_mm", self.contact_diameter_mm < self.insulator_diameter_mm,
              "must be smaller than insulator_diameter_mm")
        check(self, "bulb_diameter_mm", self.bulb_diameter_mm > self.base_major_diameter_mm,
              "must be larger than base_major_diameter_mm")
        check(self, "socket_clearance_mm", self.socket_clearance_mm < self.thread_depth_mm,
              "must be smaller than thread_depth_mm, or the threads cannot mesh")
        check(self, "socket_outer_diameter_mm",
              self.socket_outer_diameter_mm >= self.base_major_diameter_mm + 2 * self.socket_clearance_mm + 4.0,
              "must leave a socket wall of at least 2 mm around the bore")
        check(self, "threads_per_inch", self.pitch_mm < self.thread_length_mm / 2,
              "gives a pitch longer than half the thread length")
        check(self, "engagement_depth_mm",
              self.pitch_mm / 4 <= self.engagement_depth_mm <= self.thread_length_mm - self.pitch_mm,
              f"must be between a quarter pitch ({self.pitch_mm / 4:.2f} mm) and thread_length_mm - "
              f"pitch ({self.thread_length_mm - self.pitch_mm:.2f} mm)")
        glass = self.overall_length_mm - self.thread_start_z_mm - self.thread_length_mm
        check(self, "overall_length_mm", glass >= 1.4 * self.bulb_diameter_mm / 2 + 5.0,
              f"leaves {glass:.1f} mm for the glass; needs at least 0.7 * bulb_diameter_mm + 5")

    @property
    def pitch_mm(self) -> float:
        return INCH_MM / self.threads_per_inch

    @property
    def thread_start_z_mm(self) -> float:
        """Bulb-frame z of the shell's lower edge (where the thread starts)."""
        return self.contact_height_mm + self.insulator_height_mm

    @property
    def mouth_z_mm(self) -> float:
        """Socket-frame z of the mouth: the shell's top edge when the bulb is seated."""
        return self.socket_floor_mm + self.thread_start_z_mm + self.thread_length_mm


def _glass_profile(p: LightbulbParams, n_neck: int = 40, n_arc: int = 48) -> np.ndarray:
    z0 = p.thread_start_z_mm + p.thread_length_mm
    rn, rb = p.neck_diameter_mm / 2, p.bulb_diameter_mm / 2
    zc = p.overall_length_mm - rb
    phi = math.radians(40.0)  # latitude below the equator where the neck joins the sphere
    p0 = np.array([rn, z0])
    p3 = np.array([rb * math.cos(phi), zc - rb * math.sin(phi)])
    t3 = np.array([math.sin(phi), math.cos(phi)])  # sphere tangent, pointing up
    span = np.linalg.norm(p3 - p0)
    p1 = p0 + 0.45 * span * np.array([0.0, 1.0])
    p2 = p3 - 0.45 * span * t3
    t = np.linspace(0, 1, n_neck)[:, None]
    neck = (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * p1 + 3 * (1 - t) * t ** 2 * p2 + t ** 3 * p3
    a = np.linspace(-phi, math.pi / 2, n_arc)[1:-1]
    arc = np.column_stack([rb * np.cos(a), zc + rb * np.sin(a)])
    return np.vstack([[0.0, z0], neck, arc, [0.0, p.overall_length_mm]])


def thread_radius(p: LightbulbParams, theta: np.ndarray, z_local: np.ndarray) -> np.ndarray:
    """Radius of the male thread surface (bulb frame) at angle theta and height z, before taper."""
    rmaj = p.base_major_diameter_mm / 2
    phase = 2 * math.pi * (z_local - p.thread_start_z_mm - p.pitch_mm * theta / (2 * math.pi)) / p.pitch_mm
    return rmaj - p.thread_depth_mm / 2 * (1 - np.cos(phase))


def _shell(p: LightbulbParams):
    z0, z1 = p.thread_start_z_mm, p.thread_start_z_mm + p.thread_length_mm
    rmaj = p.base_major_diameter_mm / 2
    rows = max(8, int(round(p.thread_length_mm / p.pitch_mm * p.thread_samples_per_pitch)))
    zs = np.linspace(z0, z1, rows + 1)
    prof = np.vstack([[0.0, z0], np.column_stack([np.full(len(zs), rmaj), zs]), [0.0, z1]])
    ramp = p.pitch_mm / 4  # the thread runs out over the last quarter pitch below the top edge

    def offset(theta, z):
        taper = np.clip((z1 - z) / ramp, 0.0, 1.0)
        return (thread_radius(p, theta, z) - rmaj) * taper

    return g.revolve(prof, p.visual_segments, radial_offset=offset)


def generate_bulb(p: LightbulbParams) -> AssetGeometry:
    z_ins0, z_ts = p.contact_height_mm, p.thread_start_z_mm
    z_te = z_ts + p.thread_length_mm
    rc, ri = p.contact_diameter_mm / 2, p.insulator_diameter_mm / 2
    rmaj = p.base_major_diameter_mm / 2
    n = p.visual_segments
    glass = g.revolve(_glass_profile(p), n)
    shell = _shell(p)
    insulator = g.revolve(np.array([[0, z_ins0], [ri, z_ins0], [ri, z_ts], [0, z_ts]]), n)
    contact = g.revolve(np.array([[0, 0], [0.7 * rc, 0], [rc, 0.4 * p.contact_height_mm],
                                  [rc, z_ins0], [0, z_ins0]]), n)
    base_vol = shell.volume + insulator.volume + contact.volume
    visuals = [
        VisualPiece("glass", glass, rgba("e8eef5", 0.45), p.glass_mass_g),
        VisualPiece("shell", shell, rgba("b8b8b0"), p.base_mass_g * shell.volume / base_vol),
        VisualPiece("insulator", insulator, rgba("1a1a1a"), p.base_mass_g * insulator.volume / base_vol),
        VisualPiece("contact", contact, rgba("c9a24a"), p.base_mass_g * contact.volume / base_vol),
    ]
    hulls = [
        g.prism(g.regular_polygon(BULB_SEGMENTS, rmaj), z_ts, z_te),
        g.prism(g.regular_polygon(24, ri), z_ins0, z_ts),
        g.prism(g.regular_polygon(24, rc), 0.0, z_ins0),
    ]
    settings = CoacdSettings(threshold=p.coacd_threshold, max_convex_hull=p.coacd_max_hulls)
    # CoACD input: the same glass profile, coarser (48 segments, <= 0.07 mm from the visual), which
    # keeps the parts' vertex counts (and PyBullet's support-point cost) low.
    coarse = g.revolve(_glass_profile(p, 16, 20), 48)
    link = LinkGeometry(
        "bulb", visuals, hulls, [CoacdJob("glass", coarse, settings)],
        decomposition="glass: CoACD (organic, concave neck); threaded shell, insulator, contact: "
                      "analytic prisms (CoACD would smear the 1 mm thread; the shell prism is the "
                      "thread crest envelope)")
    facts = {
        "frame": "origin at the foot contact tip, +z along the axis toward the glass",
        "thread_pitch_mm": p.pitch_mm,
        "threads_per_inch": p.threads_per_inch,
        "thread_hand": "right",
        "thread_start_z_mm": z_ts,
        "thread_end_z_mm": z_te,
        "thread_major_radius_mm": rmaj,
        "thread_minor_radius_mm": rmaj - p.thread_depth_mm,
        "thread_formula": "r = R_major - depth/2 * (1 - cos(2 pi (z - thread_start_z - pitch*theta/(2 pi)) / pitch))",
        "shell_collision_circumradius_mm": rmaj,
        "shell_collision_segments": BULB_SEGMENTS,
        "counterpart": "bulb_socket",
        "clearance_mm": p.socket_clearance_mm,
        "axis": [0.0, 0.0, 1.0],
    }
    d = p.bulb_diameter_mm
    return AssetGeometry([link], facts, (d, d, p.overall_length_mm),
                         frame_doc=facts["frame"])


def generate_socket(p: LightbulbParams) -> AssetGeometry:
    rmaj = p.base_major_diameter_mm / 2
    c = p.socket_clearance_mm
    bore = rmaj + c  # apothem of the collision bore = crest radius + clearance
    r_out = p.socket_outer_diameter_mm / 2
    h = p.mouth_z_mm
    floor = p.socket_floor_mm
    z_ledge = h - p.engagement_depth_mm
    n = p.wall_segments
    pitch = p.pitch_mm
    z_ts = p.thread_start_z_mm

    # Visual: porcelain cup whose bore carries the female thread below the ledge and is smooth
    # (radius = bore) in the mouth above it.
    rows = max(8, int(round((h - floor) / pitch * p.thread_samples_per_pitch)))
    zs = np.linspace(h, floor, rows + 1)
    prof = np.vstack([[0.0, 0.0], [r_out, 0.0], [r_out, h],
                      np.column_stack([np.full(len(zs), bore), zs]), [0.0, floor]])
    ramp = pitch / 4

    def female(theta, z):
        # Mating surface of the seated bulb (origin at z = floor, yaw 0), pushed out by c.
        taper = np.clip((z_ledge - z) / ramp, 0.0, 1.0)
        phase = 2 * math.pi * (z - floor - z_ts - pitch * theta / (2 * math.pi)) / pitch
        return -p.thread_depth_mm / 2 * (1 - np.cos(phase)) * taper

    cup = g.revolve(prof, p.visual_segments, radial_offset=female)
    wall_in = g.polygon_by_apothem(n, bore, 0.0)
    wall_out = g.regular_polygon(n, r_out, math.pi / n)
    hulls = g.annulus_wedges(wall_in, wall_out, floor, h) + [g.prism(wall_out, 0.0, floor)]
    body = LinkGeometry(
        "socket", [VisualPiece("porcelain", cup, rgba("eeeae0"), p.socket_mass_g)], hulls,
        decomposition=f"analytic: {n} convex wedges around a regular {n}-gon bore (apothem = crest "
                      "radius + clearance) and a floor prism; CoACD cannot keep a 0.4 mm gap")
    ri = p.insulator_diameter_mm / 2
    r_in, r_out = 0.5 * (ri + rmaj), bore + 1.0  # passes the insulator, holds the shell rim
    half_t = r_out * math.tan(math.pi / LEDGE_BOXES)
    ledge = []
    for k in range(LEDGE_BOXES):
        a = 2 * math.pi * k / LEDGE_BOXES
        c_, s_ = math.cos(a), math.sin(a)
        rc = 0.5 * (r_in + r_out)
        # 3 mm thick: a box primitive must be thicker than twice PyBullet's 1 mm margin, which it
        # keeps on a child link.
        ledge.append(Box((rc * c_, rc * s_, z_ledge - 1.5), (0.5 * (r_out - r_in), half_t, 1.5),
                         ((c_, -s_, 0.0), (s_, c_, 0.0), (0.0, 0.0, 1.0))))
    stop = LinkGeometry(
        "thread_stop", [], boxes=ledge, parent="socket", mass_g=1.0,
        decomposition=f"{LEDGE_BOXES} box primitives forming an invisible ledge (the engaged-thread "
                      "stand-in; boxes keep exact faces on a child link, see spec.LinkGeometry)")
    engaged_z = z_ledge - z_ts
    facts = {
        "frame": "origin at the centre of the socket underside, +z up",
        "mouth_z_mm": h,
        "bore_apothem_mm": bore,
        "bore_segments": n,
        "floor_z_mm": floor,
        "thread_stop_link": "thread_stop",
        "thread_stop_z_mm": z_ledge,
        "seated_origin_z_mm": floor,
        "engaged_origin_z_mm": engaged_z,
        "engaged_yaw_deg": math.degrees(2 * math.pi * (engaged_z - floor) / pitch) % 360.0,
        "turns_to_seat": (engaged_z - floor) / pitch,
        "screw_relation": "bulb origin z = seated_origin_z_mm + pitch * yaw / (2 pi), yaw about socket +z",
        "thread_pitch_mm": pitch,
        "thread_hand": "right",
        "counterpart": "lightbulb",
        "clearance_mm": c,
        "clearance_max_mm": bore / math.cos(math.pi / n) - rmaj,
        "axis": [0.0, 0.0, 1.0],
    }
    d = p.socket_outer_diameter_mm
    return AssetGeometry([body, stop], facts, (d, d, h), frame_doc=facts["frame"])


def bulb_hull_bounds(p: LightbulbParams) -> tuple[int, int]:
    return (3 + 1, 3 + p.coacd_max_hulls)


def socket_hull_bounds(p: LightbulbParams) -> tuple[int, int]:
    n = p.wall_segments + 1 + LEDGE_BOXES
    return (n, n)
