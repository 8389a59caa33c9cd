"""Analytic indentation maps for optics tests."""

import numpy as np


def sphere_indentation(cfg, radius_mm: float, depth_mm: float, centre_mm=(0.0, 0.0)) -> np.ndarray:
    """Penetration (mm) of a sphere of radius R sunk d into a flat gel, at the given centre
    (sensor x right, y down, from the image centre)."""
    h, w = cfg.height_px, cfg.width_px
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    x = (xx - (w - 1) / 2) * cfg.mm_per_px - centre_mm[0]
    y = (yy - (h - 1) / 2) * cfg.mm_per_px - centre_mm[1]
    r2 = x * x + y * y
    z = np.sqrt(np.maximum(radius_mm ** 2 - r2, 0.0)) - (radius_mm - depth_mm)
    return np.where(r2 < radius_mm ** 2, np.maximum(z, 0.0), 0.0).astype(np.float32)
