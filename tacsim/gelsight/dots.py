"""The marker dots drawn into an image: antialiased discs over a clean float image, then noise.

Pure functions of arrays, below both `constants` (which draws the untouched gel's reference images
once) and `optics_numpy` (which draws the displaced dots of every frame), so neither imports the other.
"""

from __future__ import annotations

import math

import numpy as np


def dot_patches(positions_px: np.ndarray, radius_px: float, height: int, width: int):
    """Pixels covered by antialiased dots: (flat pixel indices, coverage in [0, 1]) for in-image pixels."""
    r = int(math.ceil(radius_px + 1))
    offs = np.arange(-r, r + 1)
    cx = np.rint(positions_px[:, 0]).astype(np.int64)
    cy = np.rint(positions_px[:, 1]).astype(np.int64)
    px = cx[:, None, None] + offs[None, None, :]
    py = cy[:, None, None] + offs[None, :, None]
    dist = np.sqrt((px - positions_px[:, 0, None, None]) ** 2 + (py - positions_px[:, 1, None, None]) ** 2)
    cov = np.clip(radius_px + 0.5 - dist, 0.0, 1.0).astype(np.float32)
    ok = (px >= 0) & (px < width) & (py >= 0) & (py < height) & (cov > 0)
    return (py * width + px)[ok], cov[ok]


def draw_dots(clean: np.ndarray, positions_px: np.ndarray, radius_px: float, dot_rgb: np.ndarray,
              noise: np.ndarray) -> np.ndarray:
    """Blend dots of colour `dot_rgb` (3,) at `positions_px` (N, 2) into a clean float image (H, W, 3), add
    `noise` (H, W, 3), round and clip to uint8."""
    h, w = clean.shape[:2]
    img = clean.reshape(-1, 3).copy()
    idx, cov = dot_patches(positions_px, radius_px, h, w)
    img[idx] = img[idx] * (1.0 - cov[:, None]) + dot_rgb[None, :] * cov[:, None]
    out = np.rint(img.reshape(clean.shape) + noise)
    return np.clip(out, 0, 255).astype(np.uint8)
