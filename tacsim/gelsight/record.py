"""A touch record: what the optics and markers are given for one frame, after the depth render.

The physics (PyBullet's contacts, the gel's mechanics) and the depth render decide a frame's touch;
the optics and markers then turn it into the image. A `TouchRecord` holds every input of that second
half: the gel's indentation at the depth render's own size (before it is resized to the image), the
shear, twist, forces and contact centre the mechanics found, and the noise frame the sensor drew. So
`render_record` remakes the frame without PyBullet or SAPIEN: exactly, with the sensor that made it
(the same config and draws), or in another sensor's look (issue 32: a recorded corpus re-touched).
The contact mask is not stored: it is the indentation's support once resized (`ind > 0`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from tacsim.gelsight.constants import OpticalConstants
from tacsim.gelsight.optics_fast import render_frame
from tacsim.gelsight.optics_numpy import TactileFrame, reference_frame

NO_CENTRE = (math.nan, math.nan)


@dataclass(frozen=True, eq=False)
class TouchRecord:
    """One frame's touch after the depth render (units in the names; pixels of the output image).

    rendered: PyBullet reported contact on the gel, so the depth camera ran; without it the frame is
        the untouched gel's (`indentation_mm` None).
    indentation_mm: (h, w) float32 penetration at the depth render's size (h, w: the sensor's
        `depth_render_scale` of its image size), or None.
    noise_index: the sensor's draw from its noise bank for this frame.
    centre_px: the mechanics' contact centroid (x, y) on the image (NaN without a contact patch); the
        optics find their own centre from the indentation.
    """

    rendered: bool
    indentation_mm: np.ndarray | None
    noise_index: int
    shear_mm: tuple[float, float] = (0.0, 0.0)
    twist_rad: float = 0.0
    normal_force_n: float = 0.0
    shear_force_n: tuple[float, float] = (0.0, 0.0)
    centre_px: tuple[float, float] = NO_CENTRE


def indentation_at_output(indentation_mm: np.ndarray, width: int, height: int) -> np.ndarray:
    """The depth render's indentation (h, w) at the image size (height, width): bilinear, as the
    sensor upsamples it (its depth camera may render below the image size)."""
    if indentation_mm.shape == (height, width):
        return indentation_mm
    return cv2.resize(indentation_mm, (width, height), interpolation=cv2.INTER_LINEAR)


def render_record(record: TouchRecord, const: OpticalConstants) -> TactileFrame:
    """The frame a sensor with these constants renders from the record: with the constants that made
    it, the frame the sensor returned, bit for bit.

    Raises:
        OpticsInputError: the record's indentation is malformed (NaN, negative).
    """
    if record.indentation_mm is None:
        return reference_frame(const, record.noise_index)
    ind = indentation_at_output(np.asarray(record.indentation_mm, np.float32), const.width, const.height)
    if not ind.any():  # a sub-pixel contact: the sensor returns the untouched gel too
        return reference_frame(const, record.noise_index)
    return render_frame(ind, const, shear_mm=record.shear_mm, twist_rad=record.twist_rad,
                        noise_index=record.noise_index, normal_force_n=record.normal_force_n,
                        shear_force_n=record.shear_force_n)
