"""Batched torch twin of `optics_numpy`: the same maths on (B, H, W) tensors, CPU or GPU.

It computes every stage on the full image (no bounding-box shortcut), which suits GPUs and large
batches. It agrees with the numpy model to within rounding: see tests/tacsim/gelsight for the
stated tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from tacsim.gelsight.constants import FIELD_DOWNSAMPLE, OpticalConstants


@dataclass(frozen=True, eq=False)
class TorchConstants:
    """OpticalConstants as tensors on one device."""

    const: OpticalConstants
    device: torch.device
    field_kernels: tuple[torch.Tensor, ...]
    shear_kernel: torch.Tensor
    led_dirs: torch.Tensor
    shade_matrix: torch.Tensor     # (LED, RGB): gain * colours
    flat_offset: torch.Tensor      # (RGB,)
    background: torch.Tensor       # (H, W, 3)
    markers_initial: torch.Tensor  # (N, 2)
    markers_visible: torch.Tensor  # (N,) bool
    dot_rgb: torch.Tensor
    noise_bank: torch.Tensor       # (K, H, W, 3)
    calib_table: torch.Tensor | None = None    # (B, B, 3), calibrated mode only
    calib_zero: torch.Tensor | None = None     # (3,)
    calib_blur_kernel: torch.Tensor | None = None

    @classmethod
    def from_numpy(cls, const: OpticalConstants, device: str | torch.device | None = None) -> "TorchConstants":
        dev = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
        t = lambda a: torch.as_tensor(np.asarray(a, np.float32), device=dev)  # noqa: E731
        m = const.shading_gain * const.led_colors
        flat = np.maximum(const.led_dirs[:, 2], 0.0) @ m
        return cls(const=const, device=dev, field_kernels=tuple(t(k) for k in const.field_kernels),
                   shear_kernel=t(const.shear_kernel), led_dirs=t(const.led_dirs), shade_matrix=t(m),
                   flat_offset=t(flat), background=t(const.background),
                   markers_initial=t(const.markers_initial),
                   markers_visible=torch.as_tensor(const.markers_visible, device=dev), dot_rgb=t(const.dot_rgb),
                   noise_bank=t(const.noise_bank),
                   calib_table=None if const.calib_table is None else t(const.calib_table),
                   calib_zero=None if const.calib_zero is None else t(const.calib_zero),
                   calib_blur_kernel=None if const.calib_blur_kernel is None else t(const.calib_blur_kernel))


def area_downsample(a: torch.Tensor, f: int = FIELD_DOWNSAMPLE) -> torch.Tensor:
    """(B, H, W) -> (B, ceil(H/f), ceil(W/f)) block means, edge-padded like the numpy model."""
    ph, pw = (-a.shape[-2]) % f, (-a.shape[-1]) % f
    x = a[:, None]
    if ph or pw:
        x = F.pad(x, (0, pw, 0, ph), mode="replicate")
    return F.avg_pool2d(x, f)[:, 0]


def blur(a: torch.Tensor, kernel: torch.Tensor) -> torch.Tensor:
    """Separable Gaussian blur of (B, h, w), edges replicated (cv2.BORDER_REPLICATE)."""
    r = kernel.numel() // 2
    x = F.pad(a[:, None], (r, r, r, r), mode="replicate")
    x = F.conv2d(x, kernel.view(1, 1, 1, -1))
    x = F.conv2d(x, kernel.view(1, 1, -1, 1))
    return x[:, 0]


def upsample(a: torch.Tensor, height: int, width: int, f: int = FIELD_DOWNSAMPLE) -> torch.Tensor:
    x = F.interpolate(a[:, None], scale_factor=f, mode="bilinear", align_corners=False)[:, 0]
    return x[:, :height, :width]


def central_gradient(a: torch.Tensor, spacing: float) -> tuple[torch.Tensor, torch.Tensor]:
    p = F.pad(a[:, None], (1, 1, 1, 1), mode="replicate")[:, 0]
    gx = (p[:, 1:-1, 2:] - p[:, 1:-1, :-2]) * (0.5 / spacing)
    gy = (p[:, 2:, 1:-1] - p[:, :-2, 1:-1]) * (0.5 / spacing)
    return gx, gy


def coarse_fields(ind: torch.Tensor, tc: TorchConstants):
    ind_c = area_downsample(ind)
    spread = sum(w * blur(ind_c, k) for w, k in zip(tc.const.field_weights, tc.field_kernels))
    mask_c = area_downsample((ind > 0).to(ind.dtype))
    stick = torch.clamp(2.0 * blur(mask_c, tc.shear_kernel), max=1.0)
    return ind_c, spread, stick


def shade_height(height: torch.Tensor, tc: TorchConstants) -> torch.Tensor:
    """(B, H, W) gel depression in mm -> (B, H, W, 3) change of pixel value."""
    gx, gy = central_gradient(height, tc.const.mm_per_px)
    inv = torch.rsqrt(gx * gx + gy * gy + 1.0)
    n = torch.stack([gx, gy, torch.ones_like(gx)], dim=-1)
    lam = torch.clamp((n @ tc.led_dirs.T) * inv[..., None], min=0.0)
    return lam @ tc.shade_matrix - tc.flat_offset


def lookup_bilinear(table: torch.Tensor, max_slope: float, gx: torch.Tensor, gy: torch.Tensor) -> torch.Tensor:
    """calibration.lookup_bilinear on tensors: (B, B, 3) table at slopes (...) -> (..., 3)."""
    b = table.shape[0]
    scale = b / (2.0 * max_slope)
    u = torch.clamp((gx + max_slope) * scale - 0.5, 0, b - 1)
    v = torch.clamp((gy + max_slope) * scale - 0.5, 0, b - 1)
    u0 = torch.clamp(u.long(), max=b - 2)
    v0 = torch.clamp(v.long(), max=b - 2)
    du, dv = (u - u0)[..., None], (v - v0)[..., None]
    t00, t01 = table[u0, v0], table[u0, v0 + 1]
    t10, t11 = table[u0 + 1, v0], table[u0 + 1, v0 + 1]
    return (t00 * (1 - dv) + t01 * dv) * (1 - du) + (t10 * (1 - dv) + t11 * dv) * du


def shade_height_calibrated(height: torch.Tensor, in_contact: torch.Tensor, tc: TorchConstants) -> torch.Tensor:
    """optics_numpy.shade_height_calibrated on batches: (B, H, W) depression -> (B, H, W, 3)."""
    gx, gy = central_gradient(height, tc.const.mm_per_px)
    diff = lookup_bilinear(tc.calib_table, tc.const.calib_max_slope, gx, gy)
    diff = diff - (~in_contact).to(diff.dtype)[..., None] * tc.calib_zero
    if tc.calib_blur_kernel is not None:
        B, H, W, _ = diff.shape
        flat = blur(diff.permute(0, 3, 1, 2).reshape(B * 3, H, W), tc.calib_blur_kernel)
        diff = flat.view(B, 3, H, W).permute(0, 2, 3, 1)
    return diff


def sample_bilinear(field: torch.Tensor, points: torch.Tensor, f: int = FIELD_DOWNSAMPLE) -> torch.Tensor:
    """field (B, h, w[, C]) sampled at full-resolution pixel positions (B, N, 2) -> (B, N[, C])."""
    B, h, w = field.shape[:3]
    u = torch.clamp((points[..., 0] + 0.5) / f - 0.5, 0, w - 1)
    v = torch.clamp((points[..., 1] + 0.5) / f - 0.5, 0, h - 1)
    u0 = torch.clamp(torch.floor(u).long(), max=max(w - 2, 0))
    v0 = torch.clamp(torch.floor(v).long(), max=max(h - 2, 0))
    u1, v1 = torch.clamp(u0 + 1, max=w - 1), torch.clamp(v0 + 1, max=h - 1)
    du, dv = u - u0, v - v0
    b = torch.arange(B, device=field.device)[:, None]
    if field.ndim == 4:
        du, dv = du[..., None], dv[..., None]
    top = field[b, v0, u0] * (1 - du) + field[b, v0, u1] * du
    bottom = field[b, v1, u0] * (1 - du) + field[b, v1, u1] * du
    return top * (1 - dv) + bottom * dv


def contact_centre(ind_c: torch.Tensor, width: int, height: int, f: int = FIELD_DOWNSAMPLE) -> torch.Tensor:
    total = ind_c.sum(dim=(1, 2))
    h, w = ind_c.shape[1:]
    safe = torch.where(total > 0, total, torch.ones_like(total))
    v = (ind_c.sum(dim=2) @ torch.arange(h, dtype=ind_c.dtype, device=ind_c.device)) / safe
    u = (ind_c.sum(dim=1) @ torch.arange(w, dtype=ind_c.dtype, device=ind_c.device)) / safe
    centre = torch.stack([(u + 0.5) * f - 0.5, (v + 0.5) * f - 0.5], dim=1)
    image_centre = torch.tensor([(width - 1) / 2.0, (height - 1) / 2.0], dtype=ind_c.dtype, device=ind_c.device)
    return torch.where((total > 0)[:, None], centre, image_centre)


def marker_displacement(spread: torch.Tensor, stick: torch.Tensor, shear_mm: torch.Tensor,
                        twist_rad: torch.Tensor, centre: torch.Tensor, tc: TorchConstants) -> torch.Tensor:
    B = spread.shape[0]
    init = tc.markers_initial[None].expand(B, -1, -1)
    if init.shape[1] == 0:
        return init.clone()
    gx, gy = central_gradient(spread, tc.const.mm_per_px * FIELD_DOWNSAMPLE)
    slope = sample_bilinear(torch.stack([gx, gy], dim=-1), init)
    s = sample_bilinear(stick, init)[..., None]
    d_mm = -tc.const.bulge_gain * slope + s * shear_mm[:, None, :]
    rel = init - centre[:, None, :]
    c, sn = torch.cos(twist_rad)[:, None], torch.sin(twist_rad)[:, None]
    twist = torch.stack([(c - 1) * rel[..., 0] - sn * rel[..., 1], sn * rel[..., 0] + (c - 1) * rel[..., 1]], dim=-1)
    return init + d_mm / tc.const.mm_per_px + s * twist


def draw_dots(clean: torch.Tensor, positions: torch.Tensor, tc: TorchConstants) -> torch.Tensor:
    """Blend antialiased dots into clean images (B, H, W, 3); returns a new tensor."""
    B, H, W, _ = clean.shape
    radius = tc.const.dot_radius_px
    r = int(np.ceil(radius + 1))
    offs = torch.arange(-r, r + 1, device=clean.device)
    cx, cy = torch.round(positions[..., 0]).long(), torch.round(positions[..., 1]).long()
    px = cx[..., None, None] + offs[None, None, None, :]
    py = cy[..., None, None] + offs[None, None, :, None]
    dist = torch.sqrt((px - positions[..., 0, None, None]) ** 2 + (py - positions[..., 1, None, None]) ** 2)
    cov = torch.clamp(radius + 0.5 - dist, 0.0, 1.0)
    ok = (px >= 0) & (px < W) & (py >= 0) & (py < H) & (cov > 0)
    ok &= tc.markers_visible.view(1, -1, 1, 1)
    b = torch.arange(B, device=clean.device).view(B, 1, 1, 1).expand_as(px)
    idx = ((b * H + py) * W + px)[ok]
    a = cov[ok][:, None]
    flat = clean.reshape(-1, 3).clone()
    flat[idx] = flat[idx] * (1 - a) + tc.dot_rgb[None, :] * a
    return flat.view(B, H, W, 3)


@torch.no_grad()
def render_batch(indentation_mm, tc: TorchConstants, shear_mm=None, twist_rad=None, noise_index=None):
    """Render B frames at once.

    Args:
        indentation_mm: (B, H, W) penetration maps in mm (tensor or array).
        shear_mm: (B, 2) tangential displacement in the sensor frame (mm); default zeros.
        twist_rad: (B,) rotation about the outward normal; default zeros.
        noise_index: (B,) index into the noise bank; default zeros.
    Returns:
        (images (B, H, W, 3) uint8, markers_current (B, N, 2) float32), on tc.device.
    """
    ind = torch.as_tensor(indentation_mm, dtype=torch.float32, device=tc.device)
    const = tc.const
    if ind.ndim != 3 or tuple(ind.shape[1:]) != (const.height, const.width):
        raise ValueError(f"indentation batch must have shape (B, {const.height}, {const.width}), got {tuple(ind.shape)}")
    if not torch.isfinite(ind).all() or (ind < 0).any():
        raise ValueError("indentation batch must be finite and >= 0 mm")
    B = ind.shape[0]
    shear = torch.zeros(B, 2, device=tc.device) if shear_mm is None else torch.as_tensor(shear_mm, dtype=torch.float32, device=tc.device).view(B, 2)
    twist = torch.zeros(B, device=tc.device) if twist_rad is None else torch.as_tensor(twist_rad, dtype=torch.float32, device=tc.device).view(B)
    k = torch.zeros(B, dtype=torch.long, device=tc.device) if noise_index is None else torch.as_tensor(noise_index, device=tc.device).long().view(B)
    ind_c, spread, stick = coarse_fields(ind, tc)
    height = torch.maximum(ind, upsample(spread, const.height, const.width))
    if tc.calib_table is not None:
        clean = tc.background[None] + shade_height_calibrated(height, ind > 0, tc)
    else:
        clean = tc.background[None] + shade_height(height, tc)
    markers = marker_displacement(spread, stick, shear, twist, contact_centre(ind_c, const.width, const.height), tc)
    img = draw_dots(clean, markers, tc) + tc.noise_bank[k % tc.noise_bank.shape[0]]
    return torch.clamp(torch.round(img), 0, 255).to(torch.uint8), markers
