"""Gel mechanics: the normal force from the indentation field, shear and twist from the load the gel
transmits. Pure functions of arrays and numbers (millimetres, newtons, radians), so each can be
tested without a scene; `GelSightSensor.read` wires them to PyBullet's contact points.

Model (stated in docs/sensor.md, constants in the sensor YAML):

- Normal: an elastic foundation (Winkler layer) of thickness h bonded to the rigid window. The
  pressure at a point is proportional to the local indentation, p = E_c * delta / h, so the normal
  force is E_c / h times the indented volume. It depends on the contact's shape and area only, not
  on how many contact points the physics engine reports or how the indenter is tessellated; a
  sphere's force follows the volume of its spherical cap, pi d^2 (3R - d) / 3 (F ~ d^2 for shallow
  presses), not a linear spring.
- Tangential: the layer is a shear spring of stiffness k (N/mm) between the window and the contact
  (a thin bonded layer has k ~ G A / h); the tangential load F_t the gel carries shears its surface
  by F_t / k. Twist likewise: a torque T about the normal turns the contact by T / k_twist, with
  k_twist = k * J / A (the same layer's shear over the contact's polar moment of area J).
- Friction: the surface sticks while the shear force stays under mu * N (the torque under
  mu * N * rho, rho the pressure-weighted mean radius of the contact); beyond that it slips and the
  shear stays at the limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Smallest radius of gyration (mm) used for the twist stiffness: a point contact would otherwise
# turn without bound under the tiny torques PyBullet reports for it.
MIN_GYRATION_RADIUS_MM = 0.5


@dataclass(frozen=True)
class ContactPatch:
    """Integrals of an indentation map (the sensor's view of one contact)."""

    area_mm2: float                  # indented area
    volume_mm3: float                # integral of the indentation over the area
    centroid_px: tuple[float, float]  # indentation-weighted centre (x right, y down), pixels
    gyration_mm2: float              # J / A: polar moment of the area about the centroid per unit area
    mean_radius_mm: float            # indentation-weighted mean distance from the centroid

    @property
    def empty(self) -> bool:
        return self.area_mm2 <= 0.0


EMPTY_PATCH = ContactPatch(0.0, 0.0, (0.0, 0.0), 0.0, 0.0)


def contact_patch(indentation_mm: np.ndarray, mm_per_px: float) -> ContactPatch:
    """Area, volume, centroid and moments of an indentation map (H, W) in mm."""
    ind = np.asarray(indentation_mm, np.float64)
    rows = np.flatnonzero(ind.any(axis=1))
    if len(rows) == 0:
        return EMPTY_PATCH
    cols = np.flatnonzero(ind.any(axis=0))
    y0, y1, x0, x1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    win = ind[y0:y1, x0:x1]  # only the indented box: a contact covers a small part of the image
    mask = win > 0
    px_area = mm_per_px * mm_per_px
    area = float(mask.sum()) * px_area
    total = float(win.sum())
    yy, xx = np.mgrid[y0:y1, x0:x1]
    cx, cy = float((win * xx).sum() / total), float((win * yy).sum() / total)
    r2 = ((xx - cx) ** 2 + (yy - cy) ** 2) * px_area
    gyration = float(r2[mask].mean())
    mean_r = float((win * np.sqrt(r2)).sum() / total)
    return ContactPatch(area, total * px_area, (cx, cy), gyration, mean_r)


def foundation_stiffness_n_per_mm3(modulus_mpa: float, thickness_mm: float) -> float:
    """Pressure per unit indentation of the elastic foundation, E_c / h (MPa / mm = N / mm^3)."""
    return modulus_mpa / thickness_mm


def normal_force_n(patch: ContactPatch, modulus_mpa: float, thickness_mm: float) -> float:
    """Normal force (N) of the elastic foundation: E_c / h times the indented volume."""
    return foundation_stiffness_n_per_mm3(modulus_mpa, thickness_mm) * patch.volume_mm3


def twist_stiffness_n_mm_per_rad(patch: ContactPatch, shear_stiffness_n_per_mm: float) -> float:
    """k * J / A: the shear layer under the contact resisting a rotation about the normal."""
    return shear_stiffness_n_per_mm * max(patch.gyration_mm2, MIN_GYRATION_RADIUS_MM ** 2)


def shear_limit_mm(normal_n: float, friction: float, shear_stiffness_n_per_mm: float) -> float:
    """Largest shear before the contact slips: mu * N / k."""
    return friction * max(normal_n, 0.0) / shear_stiffness_n_per_mm


def twist_limit_rad(normal_n: float, friction: float, patch: ContactPatch, shear_stiffness_n_per_mm: float) -> float:
    """Largest twist before torsional slip: mu * N * rho / k_twist."""
    torque = friction * max(normal_n, 0.0) * max(patch.mean_radius_mm, MIN_GYRATION_RADIUS_MM)
    return torque / twist_stiffness_n_mm_per_rad(patch, shear_stiffness_n_per_mm)


def clamp_norm(v: np.ndarray, limit: float) -> np.ndarray:
    """v scaled down to length `limit` if it is longer."""
    v = np.asarray(v, np.float64)
    n = float(np.linalg.norm(v))
    return v if n <= limit or n == 0.0 else v * (limit / n)


def load_shear(force_t_n, torque_n_mm: float, normal_n: float, patch: ContactPatch, friction: float,
               shear_stiffness_n_per_mm: float) -> tuple[np.ndarray, float]:
    """Shear (mm, x and y) and twist (rad) of the gel carrying a tangential force (N) and a torque
    about its normal (N mm), each stopped at its friction limit (slip)."""
    k = shear_stiffness_n_per_mm
    shear = clamp_norm(np.asarray(force_t_n, np.float64) / k, shear_limit_mm(normal_n, friction, k))
    tw_lim = twist_limit_rad(normal_n, friction, patch, k)
    twist = float(np.clip(torque_n_mm / twist_stiffness_n_mm_per_rad(patch, k), -tw_lim, tw_lim))
    return shear, twist


def spherical_cap_volume_mm3(radius_mm: float, depth_mm: float) -> float:
    """Volume of a sphere of radius R below a plane at depth d: pi d^2 (3R - d) / 3."""
    return math.pi * depth_mm ** 2 * (3.0 * radius_mm - depth_mm) / 3.0


# -- PyBullet's compliance: the engine's gel follows the foundation -------------------------------
# PyBullet's gel is a penalty per contact point (F_i = k * penetration_i), which cannot follow area.
# The gel link's k is instead a controlled quantity: at each sensor read it moves toward the value at
# which the engine's summed normal force on the gel equals the foundation's force at the indentation
# of that same frame. Feedback on the summed force, rather than a k computed from the geometry,
# is right whatever PyBullet's contact-point layout and however it splits the load between them.
#
# Gain: k <- k * (F_model / F_engine)^COMPLIANCE_GAIN. Under a held depth (a press rig) the engine's
# force is proportional to k, so log k's error shrinks by 1 - gain per read; under a held load (a
# gripper pushing with its force limit) the model's force goes as k^-m (m = 1 for a flat face, 1.5
# for a line, 2 for a sphere's cap, 3 for a corner: a peg's chamfered rim), so the error shrinks by
# 1 - m * gain. 1/3 converges without overshoot for every m up to 3 (factors 0.67 to 0) and still
# converges, ringing, up to m = 6; 0.5 made a held peg's corner contact ring (model force 92, 12,
# 49, 25, 21 N at a constant 20 N grip).
COMPLIANCE_GAIN = 1.0 / 3.0
# A contact's first update takes the whole step, k <- k * F_model / F_engine: exact under a held
# depth (F_engine goes with k) and for a flat face under a held load, and the later updates' 1/3
# take back what it overshoots on a curved one (a sphere's cap, m = 2: the error flips once; the x2
# cap bounds it). With 1/3 from the start a grasp settled at the config's stiffness took four reads
# to converge, and those four frames were most of a held part's imprint noise (PegInHole seed 0
# held in free space: force 17.1, 17.9, 18.5, 19.0, then 19.3 N; sd 0.57 N against 0.09 N).
COMPLIANCE_FIRST_GAIN = 1.0
# No update while the two forces agree within 5 %: at steady state k stays exactly constant (no
# chatter from contact noise), and two runs whose renders differ in the last digits (another
# tactile size) keep the same k and hence the same physics.
COMPLIANCE_DEADBAND = 0.05
# At most x2 (or /2) per read, so one transient frame (an impact) cannot throw k far.
COMPLIANCE_MAX_STEP = 2.0
# k lives on a 1 % log grid: an update that lands within a grid step of another run's gives the same k.
COMPLIANCE_GRID = 1.01
# Below this engine load (N) the ratio is contact noise (a grazing touch), not a force to match.
COMPLIANCE_MIN_FORCE_N = 0.05


def compliance_update(stiffness_n_per_m: float, model_force_n: float, engine_force_n: float,
                      stiffness_range_n_per_m: tuple[float, float], first: bool = False) -> float:
    """One feedback step of the gel link's PyBullet contact stiffness (N/m).

    Args:
        stiffness_n_per_m: the stiffness PyBullet used for the frame.
        model_force_n: the foundation's normal force at that frame's indentation.
        engine_force_n: PyBullet's summed normal force on the gel in the same frame.
        stiffness_range_n_per_m: (lowest, highest) stiffness allowed.
        first: the contact's first update (COMPLIANCE_FIRST_GAIN instead of COMPLIANCE_GAIN).

    Returns:
        The stiffness for the next frame: unchanged within the dead band or without a usable force,
        else moved by (model / engine)^gain, at most x2 either way, on the 1 % grid, in the range.
    """
    if model_force_n <= 0.0 or engine_force_n <= COMPLIANCE_MIN_FORCE_N:
        return stiffness_n_per_m
    ratio = model_force_n / engine_force_n
    if abs(math.log(ratio)) <= math.log1p(COMPLIANCE_DEADBAND):
        return stiffness_n_per_m
    gain = COMPLIANCE_FIRST_GAIN if first else COMPLIANCE_GAIN
    step = min(max(ratio ** gain, 1.0 / COMPLIANCE_MAX_STEP), COMPLIANCE_MAX_STEP)
    g = math.log(COMPLIANCE_GRID)
    k = math.exp(round(math.log(stiffness_n_per_m * step) / g) * g)
    lo, hi = stiffness_range_n_per_m
    return min(max(k, lo), hi)
