"""GelSight Mini fingertip: housing and gel pad, with the frames the sensor and the gripper need.

Frames (millimetres, before the builder moves link frames to the centre of mass):

* Asset frame = **mount frame**: origin at the centre of the housing's back face (the face that is
  bolted to the gripper finger), +z through the housing toward the gel (the direction the gel faces,
  i.e. the finger's closing direction), +x along the housing's long side (along the finger, toward
  its tip), +y = z cross x. To attach it to a Franka (or any) finger, add a fixed joint from the
  finger link whose origin maps this frame onto the finger's pad: for a finger link with its length
  along +z and closing direction -y, the rotation has columns x_m = (0, 0, 1), y_m = (-1, 0, 0),
  z_m = (0, -1, 0) (URDF rpy = (pi/2, -pi/2, 0); the meta lists the matrix).
* **Gel surface frame** (``gel_surface_pose_in_mount``): origin at the centre of the gel's outer
  (contact) surface, +z the outward normal (away from the housing), +x along the sensing area's
  long side (the image width, 320 px), +y along its short side (image height, 240 px). It is the
  mount frame translated by housing_depth + gel_thickness along +z. A depth camera for the sensor
  sits on the -z side of this frame looking along +z; what it sees within ``gel_thickness_mm`` of
  the surface is indentation.

Links: ``housing`` (root) and ``gel`` (fixed joint) so that PyBullet contacts on the gel link can
gate the tactile render. Both collide as URDF box primitives (the housing's chamfer is visual only):
a box keeps its exact faces under PyBullet's default 1 mm margin (which it rounds into the edges),
so the fingertip stays exact when merged into a robot URDF, where it is not the base link.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import geometry as g
from .spec import AssetGeometry, Box, LinkGeometry, VisualPiece, check, check_positive, rgba

GENERATOR_VERSION = 1


@dataclass(frozen=True)
class FingertipParams:
    """GelSight Mini-like fingertip, millimetres and grams (housing about 32 x 28 x 24 mm overall).

    Attributes:
        housing_length_mm (x), housing_width_mm (y), housing_depth_mm (z, mount face to gel base).
        housing_chamfer_mm: chamfer of the housing's four edges parallel to z.
        gel_length_mm (x), gel_width_mm (y), gel_thickness_mm (z): the elastomer pad.
        sensing_length_mm, sensing_width_mm: the imaged area on the gel (GelSight Mini: 20.3 x 15.2
            mm at 0.0634 mm/px, 320 x 240 px); must fit on the gel.
        housing_mass_g, gel_mass_g: masses.
    """

    housing_length_mm: float = 32.0
    housing_width_mm: float = 28.0
    housing_depth_mm: float = 20.0
    housing_chamfer_mm: float = 2.0
    gel_length_mm: float = 24.0
    gel_width_mm: float = 19.0
    gel_thickness_mm: float = 4.0
    sensing_length_mm: float = 20.3
    sensing_width_mm: float = 15.2
    housing_mass_g: float = 20.0
    gel_mass_g: float = 2.0

    def __post_init__(self) -> None:
        check_positive(self, "housing_length_mm", "housing_width_mm", "housing_depth_mm",
                       "gel_length_mm", "gel_width_mm", "gel_thickness_mm", "sensing_length_mm",
                       "sensing_width_mm", "housing_mass_g", "gel_mass_g")
        check(self, "housing_chamfer_mm",
              0.0 <= self.housing_chamfer_mm < 0.25 * min(self.housing_length_mm, self.housing_width_mm),
              "must be >= 0 and less than a quarter of the housing's smaller side")
        check(self, "gel_length_mm", self.gel_length_mm <= self.housing_length_mm - 2 * self.housing_chamfer_mm,
              "must fit on the housing face (housing_length_mm - 2 * chamfer)")
        check(self, "gel_width_mm", self.gel_width_mm <= self.housing_width_mm - 2 * self.housing_chamfer_mm,
              "must fit on the housing face (housing_width_mm - 2 * chamfer)")
        check(self, "sensing_length_mm", self.sensing_length_mm <= self.gel_length_mm,
              "must fit on the gel (<= gel_length_mm)")
        check(self, "sensing_width_mm", self.sensing_width_mm <= self.gel_width_mm,
              "must fit on the gel (<= gel_width_mm)")
        check(self, "gel_thickness_mm", self.gel_thickness_mm <= self.housing_depth_mm,
              "must not exceed housing_depth_mm")


def _chamfered_rect(lx: float, ly: float, c: float) -> np.ndarray:
    x, y = lx / 2, ly / 2
    if c <= 0:
        return np.array([[-x, -y], [x, -y], [x, y], [-x, y]])
    return np.array([[-x + c, -y], [x - c, -y], [x, -y + c], [x, y - c], [x - c, y], [-x + c, y],
                     [-x, y - c], [-x, -y + c]])


def generate_fingertip(p: FingertipParams) -> AssetGeometry:
    d, t = p.housing_depth_mm, p.gel_thickness_mm
    housing = g.prism(_chamfered_rect(p.housing_length_mm, p.housing_width_mm, p.housing_chamfer_mm), 0.0, d)
    gel = g.box((-p.gel_length_mm / 2, -p.gel_width_mm / 2, d), (p.gel_length_mm / 2, p.gel_width_mm / 2, d + t))
    hx, hy = p.housing_length_mm / 2, p.housing_width_mm / 2
    gx, gy = p.gel_length_mm / 2, p.gel_width_mm / 2
    links = [
        LinkGeometry("housing", [VisualPiece("housing", housing, rgba("2b2b2e"), p.housing_mass_g)],
                     boxes=[Box((0.0, 0.0, d / 2), (hx, hy, d / 2))],
                     decomposition="one box primitive (the chamfer is visual only)"),
        LinkGeometry("gel", [VisualPiece("gel", gel, rgba("d8d8d0", 0.9), p.gel_mass_g)],
                     boxes=[Box((0.0, 0.0, d + t / 2), (gx, gy, t / 2))], parent="housing",
                     decomposition="one box primitive (exact faces whatever PyBullet's margin)"),
    ]
    surface_z = d + t
    finger_rot = [[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]
    facts = {
        "frame": "mount frame: origin at the centre of the housing back face, +z toward the gel, +x along the finger",
        "mount_frame": "asset frame (identity)",
        "gel_link": "gel",
        "housing_link": "housing",
        "gel_surface_pose_in_mount": {"position_mm": [0.0, 0.0, surface_z], "quaternion_xyzw": [0.0, 0.0, 0.0, 1.0]},
        "gel_back_z_mm": d,
        "gel_thickness_mm": t,
        "gel_size_mm": [p.gel_length_mm, p.gel_width_mm],
        "sensing_area_mm": [p.sensing_length_mm, p.sensing_width_mm],
        "sensing_axes": "gel-surface x = image width (320 px), y = image height (240 px), z = outward normal",
        "example_finger_rotation": {"finger_axes": "length +z, closing direction -y",
                                    "matrix_rows": finger_rot, "urdf_rpy": [math.pi / 2, -math.pi / 2, 0.0]},
    }
    ext = (p.housing_length_mm, p.housing_width_mm, d + t)
    return AssetGeometry(links, facts, ext, frame_doc=facts["frame"])


def fingertip_hull_bounds(p: FingertipParams) -> tuple[int, int]:
    return (2, 2)
