"""Arrays derived once from a SensorConfig: background, kernels, marker grid, noise bank.

These are data, computed from the config alone, so the optical functions that use them stay pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from tacsim.gelsight.config import SensorConfig
from tacsim.gelsight.dots import draw_dots

# Elastic fields (the gel's spread, marker motion) are smooth on the scale of the smallest kernel
# (~0.25 mm = 4 px), so they are computed on a grid this many times coarser than the image: 1/16 of
# the pixels, with bilinear upsampling back. The sharp part of the surface comes from the
# full-resolution indentation itself (see elastic_deformation).
FIELD_DOWNSAMPLE = 4


def gaussian_kernel_1d(sigma_px: float) -> np.ndarray:
    """Normalised 1-D Gaussian, truncated at 3 sigma (odd length, at least 3)."""
    radius = max(1, int(math.ceil(3.0 * sigma_px)))
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    k = np.exp(-0.5 * (x / sigma_px) ** 2)
    return (k / k.sum()).astype(np.float32)


@dataclass(frozen=True, eq=False)
class OpticalConstants:
    """Everything the optical functions need besides the per-frame inputs."""

    width: int
    height: int
    mm_per_px: float
    gel_thickness_mm: float
    field_kernels: tuple[np.ndarray, ...]   # 1-D Gaussians on the coarse field grid
    field_weights: tuple[float, ...]
    shear_kernel: np.ndarray                # 1-D Gaussian (coarse grid) for the stick region's spread
    led_dirs: np.ndarray                    # (3 LEDs, 3 xyz) unit vectors
    led_colors: np.ndarray                  # (3 LEDs, 3 RGB)
    ambient: float
    shading_gain: float
    background: np.ndarray                  # (H, W, 3) float32, flat gel without markers
    flat_shading: np.ndarray                # (3,) shading of an undeformed surface
    markers_initial: np.ndarray             # (N, 2) float32 pixel coordinates (x, y)
    markers_visible: np.ndarray             # (N,) bool: False for dots missing from the gel
    dot_radius_px: float
    dot_rgb: np.ndarray                     # (3,) float32
    bulge_gain: float
    noise_bank: np.ndarray                  # (K, H, W, 3) float32 pixel noise
    noisy_background: np.ndarray            # (K, H, W, 3) uint8: rint(background + noise), clipped
    reference_images: np.ndarray            # (K, H, W, 3) uint8: the untouched gel with its markers
    # Calibrated mode (optics.calibration set; None in the analytic mode): the slope-to-RGB table
    # with gain and channel scale folded in, its zero-slope value, its slope range, and the blur of
    # the colour change (1-D Gaussian on the image grid, or None for no blur).
    calib_table: np.ndarray | None = None   # (B, B, 3) float32
    calib_zero: np.ndarray | None = None    # (3,) float32
    calib_max_slope: float = 0.0
    calib_blur_kernel: np.ndarray | None = None

    @property
    def calibrated(self) -> bool:
        return self.calib_table is not None

    @cached_property
    def field_kernel_stack(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """field_kernels as one zero-padded (K, longest) float32 array, their lengths and weights."""
        n = max(len(k) for k in self.field_kernels)
        stack = np.zeros((len(self.field_kernels), n), np.float32)
        for i, k in enumerate(self.field_kernels):
            stack[i, :len(k)] = k
        return (stack, np.array([len(k) for k in self.field_kernels], np.int64),
                np.array(self.field_weights, np.float64))

    @cached_property
    def calib_bilinear(self) -> np.ndarray:
        """calib_table per cell for a bilinear look-up (the fast path's): (4, 3, (B-1)^2) float32 with
        t(du, dv) = c0 + du c1 + dv (c2 + du c3) between the cell's corners (du along the first axis)."""
        t = self.calib_table.astype(np.float64)
        c = np.stack([t[:-1, :-1], t[1:, :-1] - t[:-1, :-1], t[:-1, 1:] - t[:-1, :-1],
                      t[1:, 1:] - t[1:, :-1] - t[:-1, 1:] + t[:-1, :-1]])          # (4, B-1, B-1, 3)
        return np.ascontiguousarray(c.transpose(0, 3, 1, 2).reshape(4, 3, -1), np.float32)

    @cached_property
    def shade_affine(self) -> np.ndarray:
        """The analytic shading's colour transform (3 RGB, 3 LEDs + offset): the LED colours folded with
        the gain, less the flat-gel shading (optics_numpy.shade_height)."""
        m = self.shading_gain * self.led_colors
        flat = np.maximum(self.led_dirs[:, 2], 0.0) @ m
        return np.concatenate([m.T, -flat[:, None]], axis=1).astype(np.float32)


def marker_grid(cfg: SensorConfig) -> np.ndarray:
    """Initial marker centres (N, 2) in pixels (x right, y down), rows x cols about the image centre."""
    m = cfg.markers
    if m.rows == 0 or m.cols == 0:
        return np.zeros((0, 2), np.float32)
    gx = (np.arange(m.cols) - (m.cols - 1) / 2.0) * m.pitch_mm
    gy = (np.arange(m.rows) - (m.rows - 1) / 2.0) * m.pitch_mm
    xx, yy = np.meshgrid(gx, gy)
    pts = np.stack([xx.ravel(), yy.ravel()], axis=1)
    a = math.radians(m.grid_rotation_deg)
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    pts = pts @ rot.T + np.asarray(m.grid_offset_mm)
    if m.dot_jitter_mm > 0:
        pts = pts + np.random.default_rng(m.layout_seed).normal(0.0, m.dot_jitter_mm, pts.shape)
    centre = np.array([(cfg.width_px - 1) / 2.0, (cfg.height_px - 1) / 2.0])
    return (pts / cfg.mm_per_px + centre).astype(np.float32)


def marker_visibility(cfg: SensorConfig) -> np.ndarray:
    n = cfg.markers.rows * cfg.markers.cols
    if cfg.markers.dot_dropout == 0:
        return np.ones(n, bool)
    # A separate stream from the jitter's, so changing one does not move the other.
    rng = np.random.default_rng([cfg.markers.layout_seed, 1])
    return rng.random(n) >= cfg.markers.dot_dropout


def shading(normals: np.ndarray, led_dirs: np.ndarray, led_colors: np.ndarray, ambient: float) -> np.ndarray:
    """Lambertian response of the three LED groups: (..., 3 xyz) unit normals -> (..., 3 RGB)."""
    lambert = np.maximum(normals @ led_dirs.T, 0.0)  # (..., 3 LEDs)
    return ambient + lambert @ led_colors


def resample_to_sensor(image: np.ndarray, src_mm_per_px: float, width: int, height: int,
                       mm_per_px: float) -> np.ndarray:
    """A calibration frame (h, w, C) seen by a sensor of another size and scale, centres aligned.

    Each sensor pixel takes the frame's value at the same distance (mm) from the optical centre,
    bilinearly; beyond the frame's field of view the edge is replicated (the GelSight Mini's
    0.0634 mm/px 320 x 240 window is 20.3 x 15.2 mm, the `taxim` frames 18.9 x 14.2 mm)."""
    import cv2
    h, w = image.shape[:2]
    k = mm_per_px / src_mm_per_px
    xs = ((np.arange(width) - (width - 1) / 2.0) * k + (w - 1) / 2.0).astype(np.float32)
    ys = ((np.arange(height) - (height - 1) / 2.0) * k + (h - 1) / 2.0).astype(np.float32)
    mx, my = np.meshgrid(xs, ys)
    return cv2.remap(np.asarray(image, np.float32), mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def _calibrated_parts(cfg: SensorConfig) -> dict:
    from tacsim.gelsight.calibration import lookup_bilinear, resolve_calibration
    o = cfg.optics
    cal = resolve_calibration(o.calibration)
    bg = resample_to_sensor(cal.background, cal.mm_per_px, cfg.width_px, cfg.height_px, cfg.mm_per_px)
    bg = np.clip(bg + np.asarray(o.calibration_background_offset, np.float32), 0, 255)
    scale = np.float32(o.calibration_gain) * np.asarray(o.calibration_channel_scale, np.float32)
    table = (cal.table.table * scale).astype(np.float32)
    blur_mm = cal.blur_mm if o.calibration_blur_mm is None else o.calibration_blur_mm
    sigma_px = blur_mm / cfg.mm_per_px
    return {"background": bg.astype(np.float32), "calib_table": table,
            "calib_zero": lookup_bilinear(table, cal.table.max_slope, np.zeros(1), np.zeros(1))[0].astype(np.float32),
            "calib_max_slope": float(cal.table.max_slope),
            # Below a tenth of a pixel a blur is a no-op; skipping it keeps the fast path exact.
            "calib_blur_kernel": gaussian_kernel_1d(sigma_px) if sigma_px >= 0.1 else None}


def build_constants(cfg: SensorConfig) -> OpticalConstants:
    w, h = cfg.width_px, cfg.height_px
    coarse_mm = cfg.mm_per_px * FIELD_DOWNSAMPLE
    dirs = np.array([led.direction for led in cfg.optics.leds], np.float64)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    colors = np.array([led.color for led in cfg.optics.leds], np.float64)
    flat = shading(np.array([0.0, 0.0, 1.0]), dirs, colors, cfg.optics.ambient)
    # Flat-gel image: base colour with a radial vignette (the LEDs light the centre best).
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    r2 = ((xx - (w - 1) / 2) ** 2 + (yy - (h - 1) / 2) ** 2) / (((w - 1) / 2) ** 2 + ((h - 1) / 2) ** 2)
    bg = np.asarray(cfg.optics.background_rgb)[None, None, :] * (1.0 - cfg.optics.vignette * r2)[..., None]
    calibrated = _calibrated_parts(cfg) if cfg.optics.calibration is not None else {}
    bg = calibrated.pop("background", bg)
    rng = np.random.default_rng(np.random.SeedSequence(cfg.noise.seed))
    noise = (rng.standard_normal((cfg.noise.bank_size, h, w, 3), dtype=np.float32)
             * np.float32(cfg.noise.pixel_sigma))
    const = OpticalConstants(
        width=w, height=h, mm_per_px=cfg.mm_per_px, gel_thickness_mm=cfg.gel.thickness_mm,
        field_kernels=tuple(gaussian_kernel_1d(s / coarse_mm) for s in cfg.gel.kernel_sigmas_mm),
        field_weights=tuple(float(x) for x in cfg.gel.kernel_weights),
        shear_kernel=gaussian_kernel_1d(cfg.markers.shear_spread_sigma_mm / coarse_mm),
        led_dirs=dirs.astype(np.float32), led_colors=colors.astype(np.float32),
        ambient=float(cfg.optics.ambient), shading_gain=float(cfg.optics.shading_gain),
        background=bg.astype(np.float32), flat_shading=flat.astype(np.float32),
        markers_initial=marker_grid(cfg), markers_visible=marker_visibility(cfg), dot_radius_px=cfg.markers.dot_radius_mm / cfg.mm_per_px,
        dot_rgb=np.asarray(cfg.markers.dot_rgb, np.float32), bulge_gain=float(cfg.markers.bulge_gain),
        noise_bank=noise,
        noisy_background=np.clip(np.rint(bg.astype(np.float32)[None] + noise), 0, 255).astype(np.uint8),
        reference_images=np.zeros((0, h, w, 3), np.uint8), **calibrated,
    )
    # The untouched gel with its markers at rest, once per noise frame (optics_numpy.reference_image).
    visible = const.markers_initial[const.markers_visible]
    refs = np.stack([draw_dots(const.background, visible, const.dot_radius_px, const.dot_rgb, const.noise_bank[k])
                     for k in range(cfg.noise.bank_size)])
    object.__setattr__(const, "reference_images", refs)
    return const
