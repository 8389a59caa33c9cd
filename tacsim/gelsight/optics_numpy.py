"""The GelSight optical model in numpy: depth -> indentation -> gel surface -> image and markers.

Every stage is a pure function of arrays (a leading batch axis is allowed where noted), so each can
be tested and benchmarked alone; `render_frame` chains them for one frame. The torch twin
(`optics_torch`) implements the same maths on batches. Image axes: x to the right, y down; the
sensor frame is x right, y down, z out of the gel toward the object (right-handed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from tacsim.gelsight.constants import FIELD_DOWNSAMPLE, OpticalConstants, shading
from tacsim.gelsight.dots import dot_patches, draw_dots

# Where the spread deformation stays below this (mm), its slope is below ~1e-3 and the shading
# changes by under ~0.1 digital number: the fast path treats such pixels as flat gel.
FLAT_EPS_MM = 1e-3


class OpticsInputError(ValueError):
    """An input array of the optical model is malformed (shape, NaN, negative depth)."""


@dataclass(frozen=True, eq=False)
class TactileFrame:
    """One sensor frame. Positions are pixels (x right, y down); forces are newtons."""

    image: np.ndarray              # (H, W, 3) uint8
    markers_initial: np.ndarray    # (N, 2) float32
    markers_current: np.ndarray    # (N, 2) float32
    indentation_mm: np.ndarray     # (H, W) float32, penetration of the object into the gel
    contact_mask: np.ndarray       # (H, W) bool
    normal_force_n: float = 0.0
    shear_mm: tuple[float, float] = (0.0, 0.0)
    twist_rad: float = 0.0
    shear_force_n: tuple[float, float] = (0.0, 0.0)

    @property
    def in_contact(self) -> bool:
        return bool(self.contact_mask.any())

    @property
    def marker_displacement(self) -> np.ndarray:
        return self.markers_current - self.markers_initial


def check_indentation(indentation_mm: np.ndarray, const: OpticalConstants) -> np.ndarray:
    """Validate an indentation map (H, W) or (B, H, W) in mm; returns it as float32."""
    a = np.asarray(indentation_mm)
    if a.ndim not in (2, 3) or a.shape[-2:] != (const.height, const.width):
        raise OpticsInputError(
            f"indentation map must have shape ({const.height}, {const.width}) or (B, {const.height}, "
            f"{const.width}) to match the sensor resolution, got {a.shape}")
    a = a.astype(np.float32, copy=False)
    lo, hi = float(a.min()), float(a.max())  # NaN propagates through min
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise OpticsInputError("indentation map contains NaN or infinite values; check the depth capture")
    if lo < 0:
        raise OpticsInputError(f"indentation must be >= 0 mm (penetration into the gel), min is {lo:.4g}")
    return a


def indentation_from_depth(depth_mm: np.ndarray, gel_thickness_mm: float) -> np.ndarray:
    """Penetration of the object into the gel, from the depth camera behind the gel.

    Args:
        depth_mm: distance from the camera plane (the gel's base) to the first surface, (..., H, W);
            0, inf or anything beyond the gel means "nothing there".
        gel_thickness_mm: the undeformed gel surface lies at this depth.
    Returns:
        float32 indentation in [0, gel_thickness_mm] (an object deeper than the gel bottoms out).
    """
    d = np.asarray(depth_mm, np.float32)
    if np.isnan(d).any():
        raise OpticsInputError("depth map contains NaN")
    ind = np.float32(gel_thickness_mm) - d
    ind[(d <= 0) | ~np.isfinite(d)] = 0.0
    return np.clip(ind, 0.0, gel_thickness_mm)


def _pad_to_multiple(a: np.ndarray, m: int) -> np.ndarray:
    ph, pw = (-a.shape[-2]) % m, (-a.shape[-1]) % m
    if ph == 0 and pw == 0:
        return a
    pad = [(0, 0)] * (a.ndim - 2) + [(0, ph), (0, pw)]
    return np.pad(a, pad, mode="edge")


def area_downsample(a: np.ndarray, f: int = FIELD_DOWNSAMPLE) -> np.ndarray:
    """Mean over f x f blocks of (..., H, W); the image is edge-padded to a multiple of f."""
    a = _pad_to_multiple(np.asarray(a, np.float32), f)
    h, w = a.shape[-2] // f, a.shape[-1] // f
    # INTER_AREA with an integer factor is exactly the block mean, and faster than reshape-mean.
    if a.ndim == 2:
        return cv2.resize(a, (w, h), interpolation=cv2.INTER_AREA)
    flat = a.reshape(-1, *a.shape[-2:])
    out = np.stack([cv2.resize(x, (w, h), interpolation=cv2.INTER_AREA) for x in flat])
    return out.reshape(*a.shape[:-2], h, w)


def blur(a: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Separable Gaussian blur of (..., h, w) with edge replication."""
    if a.ndim == 2:
        return cv2.sepFilter2D(a, cv2.CV_32F, kernel, kernel, borderType=cv2.BORDER_REPLICATE)
    flat = a.reshape(-1, *a.shape[-2:])
    out = np.stack([cv2.sepFilter2D(x, cv2.CV_32F, kernel, kernel, borderType=cv2.BORDER_REPLICATE)
                    for x in flat])
    return out.reshape(a.shape)


def upsample(a: np.ndarray, height: int, width: int, f: int = FIELD_DOWNSAMPLE) -> np.ndarray:
    """Bilinear upsampling by f (pixel centres aligned, as torch's align_corners=False), cropped."""
    flat = a.reshape(-1, *a.shape[-2:])
    h, w = flat.shape[-2] * f, flat.shape[-1] * f
    out = np.stack([cv2.resize(x, (w, h), interpolation=cv2.INTER_LINEAR) for x in flat])
    return out.reshape(*a.shape[:-2], h, w)[..., :height, :width]


def coarse_fields(indentation_mm: np.ndarray, const: OpticalConstants) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The gel's elastic fields on the coarse grid.

    Returns:
        indentation: the indentation itself, block-averaged (mm), (..., h, w).
        spread: the indentation spread by the elastic kernel pyramid (mm), (..., h, w).
        stick: how much of the gel moves with the object in shear, in [0, 1]: 1 inside the contact,
            falling off over markers.shear_spread_sigma_mm outside it.
    """
    ind_c = area_downsample(indentation_mm)
    mask_c = area_downsample((indentation_mm > 0).astype(np.float32))
    return (ind_c, *fields_from_coarse(ind_c, mask_c, const))


def fields_from_coarse(indentation_coarse: np.ndarray, mask_coarse: np.ndarray,
                       const: OpticalConstants) -> tuple[np.ndarray, np.ndarray]:
    """coarse_fields' spread and stick from the block-averaged indentation and contact mask."""
    spread = sum(w * blur(indentation_coarse, k) for w, k in zip(const.field_weights, const.field_kernels))
    # A blurred step is 0.5 at its edge: doubling makes the whole contact patch stick fully.
    stick = np.minimum(1.0, 2.0 * blur(mask_coarse, const.shear_kernel))
    return spread.astype(np.float32), stick.astype(np.float32)


def elastic_deformation(indentation_mm: np.ndarray, spread_coarse: np.ndarray) -> np.ndarray:
    """Gel surface depression (mm): it follows the object inside the contact, the spread outside."""
    h, w = indentation_mm.shape[-2:]
    return np.maximum(indentation_mm, upsample(spread_coarse, h, w))


def central_gradient(a: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """(d/dx, d/dy) of (..., H, W) by central differences, edges replicated."""
    p = np.pad(a, [(0, 0)] * (a.ndim - 2) + [(1, 1), (1, 1)], mode="edge")
    gx = (p[..., 1:-1, 2:] - p[..., 1:-1, :-2]) / np.float32(2 * spacing)
    gy = (p[..., 2:, 1:-1] - p[..., :-2, 1:-1]) / np.float32(2 * spacing)
    return gx, gy


def surface_normals(height_mm: np.ndarray, mm_per_px: float) -> np.ndarray:
    """Unit normals (..., H, W, 3) of the surface z = -height (pressed into the gel)."""
    gx, gy = central_gradient(height_mm, mm_per_px)
    n = np.stack([gx, gy, np.ones_like(gx)], axis=-1)
    return n / np.sqrt(gx * gx + gy * gy + 1.0)[..., None]


def shade(normals: np.ndarray, const: OpticalConstants) -> np.ndarray:
    """Change of pixel value (digital numbers) caused by the surface normals, (..., 3)."""
    s = shading(normals, const.led_dirs, const.led_colors, const.ambient)
    return const.shading_gain * (s - const.flat_shading)


def shade_height(height_mm: np.ndarray, const: OpticalConstants) -> np.ndarray:
    """shade(surface_normals(height)) for one (H, W) map, in fewer passes over memory (same maths)."""
    k = np.array([[-0.5, 0.0, 0.5]], np.float32) / np.float32(const.mm_per_px)
    gx = cv2.filter2D(height_mm, cv2.CV_32F, k, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.filter2D(height_mm, cv2.CV_32F, k.T, borderType=cv2.BORDER_REPLICATE)
    inv = gx * gx
    inv += gy * gy
    inv += 1.0
    np.sqrt(inv, out=inv)
    np.reciprocal(inv, out=inv)
    # cv2.transform applies a per-pixel matrix (plus offset) to a 3-channel image with SIMD: here the
    # LED directions, then the LED colours folded with the gain and the flat-gel shading.
    dots = cv2.transform(cv2.merge([gx, gy, np.ones_like(gx)]), const.led_dirs)
    dots *= inv[..., None]
    np.maximum(dots, 0.0, out=dots)
    m = const.shading_gain * const.led_colors          # (LED, RGB)
    flat = np.maximum(const.led_dirs[:, 2], 0.0) @ m
    affine = np.concatenate([m.T, -flat[:, None]], axis=1).astype(np.float32)
    return cv2.transform(dots, affine)


def shade_height_calibrated(height_mm: np.ndarray, in_contact: np.ndarray, const: OpticalConstants) -> np.ndarray:
    """Change of pixel value (H, W, 3) of a gel depression (H, W) through a real sensor's table.

    The slope (central differences, as shade_height) indexes the table bilinearly; outside the
    contact the table's zero-slope value is taken off (the flat-gel darkening belongs to the contact,
    so an untouched gel is the background); the change is then blurred as the real optics blur it.
    """
    # Slopes straight into table coordinates (bin units, bin centres at integers): the scale folds
    # into the difference kernel and the offset into filter2D's delta.
    b = const.calib_table.shape[0]
    k = np.array([[-0.5, 0.0, 0.5]], np.float32) * np.float32(b / (2.0 * const.calib_max_slope * const.mm_per_px))
    off = b / 2.0 - 0.5
    u = cv2.filter2D(height_mm, cv2.CV_32F, k, delta=off, borderType=cv2.BORDER_REPLICATE)
    v = cv2.filter2D(height_mm, cv2.CV_32F, k.T, delta=off, borderType=cv2.BORDER_REPLICATE)
    # The table as a B x B image: remap's bilinear sampling (between bin centres, edges replicated)
    # is calibration.lookup_bilinear in one pass (OpenCV 5 interpolates float maps exactly; the
    # 1/32-bin fixed point of older OpenCV is gone: optics_fast relies on it).
    diff = cv2.remap(const.calib_table, v, u, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    outside = np.logical_not(in_contact).view(np.uint8)
    cv2.subtract(diff, (*const.calib_zero.tolist(), 0.0), dst=diff, mask=outside)
    if const.calib_blur_kernel is not None:
        kern = const.calib_blur_kernel
        diff = cv2.sepFilter2D(diff, cv2.CV_32F, kern, kern, borderType=cv2.BORDER_REPLICATE)
    return diff


def sample_bilinear(field: np.ndarray, points_px: np.ndarray, f: int = FIELD_DOWNSAMPLE) -> np.ndarray:
    """Sample a coarse field (h, w[, C]) at full-resolution pixel positions (N, 2) -> (N[, C])."""
    h, w = field.shape[:2]
    u = np.clip((points_px[:, 0] + 0.5) / f - 0.5, 0, w - 1)
    v = np.clip((points_px[:, 1] + 0.5) / f - 0.5, 0, h - 1)
    u0 = np.minimum(np.floor(u).astype(np.int64), w - 2) if w > 1 else np.zeros(len(u), np.int64)
    v0 = np.minimum(np.floor(v).astype(np.int64), h - 2) if h > 1 else np.zeros(len(v), np.int64)
    u1, v1 = np.minimum(u0 + 1, w - 1), np.minimum(v0 + 1, h - 1)
    du, dv = (u - u0).astype(np.float32), (v - v0).astype(np.float32)
    if field.ndim == 3:
        du, dv = du[:, None], dv[:, None]
    top = field[v0, u0] * (1 - du) + field[v0, u1] * du
    bottom = field[v1, u0] * (1 - du) + field[v1, u1] * du
    return top * (1 - dv) + bottom * dv


def marker_displacement(initial_px: np.ndarray, spread_coarse: np.ndarray, stick_coarse: np.ndarray,
                        shear_mm: np.ndarray, twist_rad: float, centre_px: np.ndarray,
                        const: OpticalConstants) -> np.ndarray:
    """Current marker positions (N, 2): initial + bulge + shear + twist.

    - bulge: the gel bulges away from the indentation, along minus the slope of the spread field;
    - shear: the stuck region moves with the object's tangential displacement (shear_mm, x and y in
      the sensor frame), weighted by the stick field;
    - twist: rotation by twist_rad about the outward normal through the contact centre (positive is
      clockwise in the image, right-handed about z out of the gel), weighted by the stick field.
    """
    if len(initial_px) == 0:
        return initial_px.copy()
    coarse_mm = const.mm_per_px * FIELD_DOWNSAMPLE
    gx, gy = central_gradient(spread_coarse, coarse_mm)
    slope = sample_bilinear(np.stack([gx, gy], axis=-1), initial_px)
    stick = sample_bilinear(stick_coarse, initial_px)[:, None]
    d_mm = -const.bulge_gain * slope + stick * np.asarray(shear_mm, np.float32)[None, :]
    rel = initial_px - np.asarray(centre_px, np.float32)[None, :]
    c, s = math.cos(twist_rad), math.sin(twist_rad)
    twist_px = np.stack([(c - 1) * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + (c - 1) * rel[:, 1]], axis=1)
    return (initial_px + d_mm / const.mm_per_px + stick * twist_px).astype(np.float32)


def compose(clean: np.ndarray, positions_px: np.ndarray, const: OpticalConstants, noise: np.ndarray) -> np.ndarray:
    """Draw the visible dots into a clean float image (H, W, 3), add noise, round and clip to uint8.

    This is the reference formulation; render_frame does the same work only where the image differs
    from the precomputed noisy background.
    """
    return draw_dots(clean, positions_px[const.markers_visible], const.dot_radius_px, const.dot_rgb, noise)


def contact_centre(indentation_coarse: np.ndarray, width: int, height: int,
                   f: int = FIELD_DOWNSAMPLE) -> np.ndarray:
    """Indentation-weighted centroid (x, y) in full-resolution pixels, from the coarse indentation;
    the image centre when there is no contact."""
    total = float(indentation_coarse.sum())
    if total <= 0:
        return np.array([(width - 1) / 2.0, (height - 1) / 2.0], np.float32)
    h, w = indentation_coarse.shape
    v = indentation_coarse.sum(axis=1) @ np.arange(h, dtype=np.float32) / total
    u = indentation_coarse.sum(axis=0) @ np.arange(w, dtype=np.float32) / total
    return np.array([(u + 0.5) * f - 0.5, (v + 0.5) * f - 0.5], np.float32)


def reference_image(const: OpticalConstants, noise_index: int = 0) -> np.ndarray:
    """The image of the untouched gel, markers at rest (uint8 H x W x 3)."""
    return compose(const.background, const.markers_initial, const, const.noise_bank[noise_index % len(const.noise_bank)])


def reference_frame(const: OpticalConstants, noise_index: int = 0) -> TactileFrame:
    """The frame of an untouched gel (what the sensor returns when there is no contact)."""
    img = const.reference_images[noise_index % len(const.reference_images)].copy()
    z = np.zeros((const.height, const.width), np.float32)
    return TactileFrame(image=img, markers_initial=const.markers_initial,
                        markers_current=const.markers_initial.copy(), indentation_mm=z,
                        contact_mask=z.astype(bool))


def render_frame(indentation_mm: np.ndarray, const: OpticalConstants, shear_mm=(0.0, 0.0),
                 twist_rad: float = 0.0, noise_index: int = 0, normal_force_n: float = 0.0,
                 shear_force_n=(0.0, 0.0)) -> TactileFrame:
    """One tactile frame from an indentation map (H, W) in mm.

    Equal to ``compose(background + shade(...), markers, noise)`` on the full image, but the shading
    is computed only inside the box where the gel is deformed and the rest is copied from the
    precomputed noisy background: that is what makes typical contacts cheap.
    """
    ind = check_indentation(indentation_mm, const)
    if ind.ndim != 2:
        raise OpticsInputError("render_frame takes one (H, W) map; use optics_torch.render_batch for batches")
    shear = np.asarray(shear_mm, np.float32)
    if shear.shape != (2,) or not np.isfinite(shear).all() or not math.isfinite(twist_rad):
        raise OpticsInputError(f"shear_mm must be 2 finite numbers and twist_rad finite, got {shear_mm!r}, {twist_rad!r}")
    k = noise_index % len(const.noise_bank)
    if not ind.any():
        # No contact: the reference frame, exactly (and cheaply).
        return reference_frame(const, k)
    noise = const.noise_bank[k]
    ind_c, spread_c, stick_c = coarse_fields(ind, const)
    out = const.noisy_background[k].copy()
    roi = _deformed_box(spread_c, const)
    diff = None
    if roi is not None:
        y0, y1, x0, x1 = roi
        # One extra pixel on each side so the central differences inside the box are exact, and in
        # the calibrated mode the blur's reach too.
        m = 1 + (len(const.calib_blur_kernel) // 2 if const.calib_blur_kernel is not None else 0)
        if const.calibrated:
            y0, y1 = max(y0 - m + 1, 0), min(y1 + m - 1, const.height)
            x0, x1 = max(x0 - m + 1, 0), min(x1 + m - 1, const.width)
        py0, py1, px0, px1 = max(y0 - m, 0), min(y1 + m, const.height), max(x0 - m, 0), min(x1 + m, const.width)
        up = _upsample_window(spread_c, py0, py1, px0, px1)
        window = ind[py0:py1, px0:px1]
        height = np.maximum(window, up)
        if const.calibrated:
            full = shade_height_calibrated(height, window > 0, const)
        else:
            full = shade_height(height, const)
        diff = full[y0 - py0:y1 - py0, x0 - px0:x1 - px0]
        clean_roi = const.background[y0:y1, x0:x1] + diff
        out[y0:y1, x0:x1] = np.clip(np.rint(clean_roi + noise[y0:y1, x0:x1]), 0, 255).astype(np.uint8)
    centre = contact_centre(ind_c, const.width, const.height)
    current = marker_displacement(const.markers_initial, spread_c, stick_c, shear, twist_rad, centre, const)
    # Dots: blend over the clean value (background + shading), then noise, round, clip.
    idx, cov = dot_patches(current[const.markers_visible], const.dot_radius_px, const.height, const.width)
    clean = const.background.reshape(-1, 3)[idx]
    if diff is not None:
        py, px = np.divmod(idx, const.width)
        inside = (py >= y0) & (py < y1) & (px >= x0) & (px < x1)
        clean[inside] += diff[py[inside] - y0, px[inside] - x0]
    val = clean * (1.0 - cov[:, None]) + const.dot_rgb[None, :] * cov[:, None] + noise.reshape(-1, 3)[idx]
    out.reshape(-1, 3)[idx] = np.clip(np.rint(val), 0, 255).astype(np.uint8)
    return TactileFrame(image=out, markers_initial=const.markers_initial, markers_current=current,
                        indentation_mm=ind, contact_mask=ind > 0, normal_force_n=float(normal_force_n),
                        shear_mm=(float(shear[0]), float(shear[1])), twist_rad=float(twist_rad),
                        shear_force_n=(float(shear_force_n[0]), float(shear_force_n[1])))


def _upsample_window(coarse: np.ndarray, y0: int, y1: int, x0: int, x1: int, f: int = FIELD_DOWNSAMPLE) -> np.ndarray:
    """upsample(coarse)[y0:y1, x0:x1], computed from the coarse cells that window needs only."""
    h, w = coarse.shape
    cy0, cy1 = max(y0 // f - 1, 0), min((y1 - 1) // f + 2, h)
    cx0, cx1 = max(x0 // f - 1, 0), min((x1 - 1) // f + 2, w)
    # Upsampling a crop equals cropping the upsampled field except at the crop's own borders, where
    # the crop would replicate edges that are not image edges; the one-cell margin keeps those out.
    up = cv2.resize(np.ascontiguousarray(coarse[cy0:cy1, cx0:cx1]), ((cx1 - cx0) * f, (cy1 - cy0) * f),
                    interpolation=cv2.INTER_LINEAR)
    return up[y0 - cy0 * f:y1 - cy0 * f, x0 - cx0 * f:x1 - cx0 * f]


def _deformed_box(spread_coarse: np.ndarray, const: OpticalConstants):
    """Full-resolution box (y0, y1, x0, x1) covering every pixel whose height can exceed FLAT_EPS_MM."""
    rows = np.flatnonzero((spread_coarse > FLAT_EPS_MM).any(axis=1))
    if len(rows) == 0:
        return None
    cols = np.flatnonzero((spread_coarse > FLAT_EPS_MM).any(axis=0))
    f = FIELD_DOWNSAMPLE
    # Bilinear upsampling reaches one coarse cell beyond a non-zero cell.
    y0, y1 = max((rows[0] - 1) * f, 0), min((rows[-1] + 2) * f, const.height)
    x0, x1 = max((cols[0] - 1) * f, 0), min((cols[-1] + 2) * f, const.width)
    return y0, y1, x0, x1
