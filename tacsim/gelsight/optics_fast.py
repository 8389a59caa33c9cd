"""The optical model's fast path: `optics_numpy.render_frame` as a few fused numba kernels.

Same inputs, same `TactileFrame`, same maths on the same windows as the numpy reference, which stays
the reference (tests/tacsim/gelsight/test_optics_fast.py holds this path to the torch twin's stated
tolerance against it, in both optical modes). Only the layout of the work differs:
- one pass checks the map and finds the contact's box; the coarse fields are block-averaged over that
  box and blurred over its reach only (the rest of the coarse grid is zero);
- the deformed box is shaded in two loops: the gel height (bilinear upsampling of the spread, as
  cv2.resize does it), then its central-difference slope and the calibrated table's bilinear look-up
  (as cv2.remap does it) or the LED model, less the flat-gel offset outside the contact; the
  calibrated blur stays cv2.sepFilter2D, the same call as the reference's;
- rounding into the image, the marker displacement and the dots are one loop each.
fastmath only where it reorders a few float32 operations (the look-up, a row sum): the image stays
within a rounding of the reference's. Kernels compile at first use (a few seconds) and numba caches
them on disk, in a folder named by the content of the sources they are built from (`_kernel_cache_dir`). Loops index arrays directly: a view made inside an inner loop costs
reference counting that is slower than the arithmetic.
"""

from __future__ import annotations

import math

import hashlib
import os
from pathlib import Path

import cv2
import numba
import numpy as np
from numba import njit

from tacsim.gelsight import optics_numpy as on
from tacsim.gelsight.constants import FIELD_DOWNSAMPLE, OpticalConstants
from tacsim.gelsight.optics_numpy import FLAT_EPS_MM, TactileFrame



def _kernel_cache_dir() -> Path:
    """Where numba keeps these kernels: $TACSIM_CACHE_DIR/numba/<hash of the sources and numba's version>.

    numba's own cache (beside this file, or under $NUMBA_CACHE_DIR) is keyed by this file's mtime and size
    only, while the kernels freeze module constants read from optics_numpy and constants at compile time.
    A checkout whose `__pycache__` held kernels compiled from other sources was served them again, and its
    touch images differed from a fresh compile's (found by tests/test_outputs_unchanged.py, 2026-12-24).
    Keyed by content, a change to any of the three files compiles afresh.
    """
    from assets.files import cache_home
    here = Path(__file__).resolve().parent
    h = hashlib.sha256(numba.__version__.encode())
    for name in ("optics_fast.py", "optics_numpy.py", "constants.py"):
        h.update((here / name).read_bytes())
    root = Path(os.environ["NUMBA_CACHE_DIR"]) if os.environ.get("NUMBA_CACHE_DIR") else cache_home() / "numba"
    return root / h.hexdigest()[:16]


# numba reads the cache folder when a kernel is decorated (numba.core.caching: a user-provided CACHE_DIR wins):
# set it for these kernels, then put back whatever the process had.
_previous_cache_dir = numba.config.CACHE_DIR
numba.config.CACHE_DIR = str(_kernel_cache_dir())
_JIT = dict(cache=True, nogil=True)


@njit(**_JIT)
def _coarse_means(ind, y0, y1, x0, x1, f, hc, wc):
    """Block means (f x f) of ind and of (ind > 0) over the coarse cells covering rows y0:y1 and
    columns x0:x1, zero elsewhere; beyond the image the edge is replicated (area_downsample's pad)."""
    H, W = ind.shape
    ind_c = np.zeros((hc, wc), np.float32)
    mask_c = np.zeros((hc, wc), np.float32)
    inv = np.float32(1.0 / (f * f))
    one = np.float32(1.0)
    for cy in range(y0 // f, (y1 - 1) // f + 1):
        for cx in range(x0 // f, (x1 - 1) // f + 1):
            s = np.float32(0.0)
            m = np.float32(0.0)
            for dy in range(f):
                yy = min(cy * f + dy, H - 1)
                for dx in range(f):
                    v = ind[yy, min(cx * f + dx, W - 1)]
                    s += v
                    if v > 0:
                        m += one
            ind_c[cy, cx] = s * inv
            mask_c[cy, cx] = m * inv
    return ind_c, mask_c


@njit(**_JIT)
def _blur_near(a, kern, n, y0, y1, x0, x1, weight, out):
    """out += weight * blur(a, kern[:n]) for an a (h, w) that is zero outside rows y0:y1 and columns
    x0:x1: optics_numpy.blur (a separable Gaussian, edges replicated: along x, then along y) over the
    box grown by the kernel's reach, beyond which the blur is exactly zero. Each pass runs along
    contiguous memory (the first on the box transposed), so both vectorize."""
    h, w = a.shape
    r = n // 2
    gx0, gx1 = max(x0 - r, 0), min(x1 + r, w)
    gy0, gy1 = max(y0 - r, 0), min(y1 + r, h)
    bh = y1 - y0
    at = np.empty((x1 - x0, bh), np.float32)             # the box transposed: (x, y)
    for y in range(bh):
        for x in range(x1 - x0):
            at[x, y] = a[y0 + y, x0 + x]
    tt = np.zeros((gx1 - gx0, bh), np.float32)           # along x, stored (x, y)
    for x in range(gx0, gx1):
        for t in range(n):
            xx = min(max(x - r + t, 0), w - 1)
            if x0 <= xx < x1:
                kt = kern[t]
                for i in range(bh):
                    tt[x - gx0, i] += kt * at[xx - x0, i]
    gw = gx1 - gx0
    tmp = np.empty((bh, gw), np.float32)                 # back to (y, x)
    for x in range(gw):
        for y in range(bh):
            tmp[y, x] = tt[x, y]
    acc = np.empty(gw, np.float32)
    for y in range(gy0, gy1):
        for i in range(gw):
            acc[i] = 0.0
        for t in range(n):
            yy = min(max(y - r + t, 0), h - 1)
            if y0 <= yy < y1:
                kt = kern[t]
                for i in range(gw):
                    acc[i] += kt * tmp[yy - y0, i]
        for i in range(gw):
            out[y, gx0 + i] += weight * acc[i]


@njit(**_JIT)
def _coarse_fields(ind_c, mask_c, y0, y1, x0, x1, kernels, lengths, weights, shear_kernel):
    """optics_numpy.fields_from_coarse (spread, stick) for coarse maps that are zero outside rows
    y0:y1 and columns x0:x1."""
    spread = np.zeros_like(ind_c)
    for i in range(len(lengths)):
        _blur_near(ind_c, kernels[i], lengths[i], y0, y1, x0, x1, np.float32(weights[i]), spread)
    stick = np.zeros_like(mask_c)
    _blur_near(mask_c, shear_kernel, len(shear_kernel), y0, y1, x0, x1, np.float32(2.0), stick)
    one = np.float32(1.0)
    for yy in range(stick.shape[0]):
        for xx in range(stick.shape[1]):
            stick[yy, xx] = min(stick[yy, xx], one)
    return spread, stick


@njit(**_JIT)
def _deformed_box(spread, eps, f, H, W):
    """optics_numpy._deformed_box: (y0, y1, x0, x1), or y0 = -1 when nothing exceeds eps."""
    h, w = spread.shape
    r0, r1, c0, c1 = -1, -1, w, -1
    for i in range(h):
        for j in range(w):
            if spread[i, j] > eps:
                if r0 < 0:
                    r0 = i
                r1 = i
                c0 = min(c0, j)
                c1 = max(c1, j)
    if r0 < 0:
        return -1, -1, -1, -1
    return max((r0 - 1) * f, 0), min((r1 + 2) * f, H), max((c0 - 1) * f, 0), min((c1 + 2) * f, W)


@njit(**_JIT)
def _height_window(ind, spread, py0, py1, px0, px1, f):
    """max(ind, upsample(spread)) on rows py0:py1, columns px0:px1: cv2.resize's bilinear upsampling
    by f (pixel centres aligned, edges clamped), float32. Each row first blends its two coarse rows
    (cv2 blends columns first: the same sums in another order, within a float32 rounding)."""
    hc, wc = spread.shape
    w = px1 - px0
    out = np.empty((py1 - py0, w), np.float32)
    one = np.float32(1.0)
    xi = np.empty(w, np.int64)
    xj = np.empty(w, np.int64)
    xa = np.empty(w, np.float32)
    for x in range(px0, px1):
        s = np.float32((x + 0.5) / f - 0.5)
        i = int(math.floor(s))
        a = s - np.float32(i)
        if i < 0:
            i, a = 0, np.float32(0.0)
        elif i >= wc - 1:
            i, a = wc - 1, np.float32(0.0)
        xi[x - px0], xj[x - px0], xa[x - px0] = i, min(i + 1, wc - 1), a
    lo, hi = xi[0], xj[w - 1] + 1
    blend = np.empty(wc, np.float32)
    for y in range(py0, py1):
        s = np.float32((y + 0.5) / f - 0.5)
        j = int(math.floor(s))
        b = s - np.float32(j)
        if j < 0:
            j, b = 0, np.float32(0.0)
        elif j >= hc - 1:
            j, b = hc - 1, np.float32(0.0)
        r0, r1 = spread[j], spread[min(j + 1, hc - 1)]
        for i in range(lo, hi):
            blend[i] = r0[i] * (one - b) + r1[i] * b
        row, o = ind[y], out[y - py0]
        for x in range(w):
            a = xa[x]
            up = blend[xi[x]] * (one - a) + blend[xj[x]] * a
            v = row[px0 + x]
            o[x] = v if v > up else up
    return out


@njit(**_JIT)
def _slopes_row(hr, hm, hp, k, off, su, sv):
    """filter2D's [-k, 0, k] (plus off) along a row of height and across its neighbours hm, hp."""
    w = hr.shape[0]
    for x in range(1, w - 1):
        su[x] = off + (-k) * hr[x - 1] + k * hr[x + 1]
    su[0] = off + (-k) * hr[0] + k * hr[min(1, w - 1)]
    su[w - 1] = off + (-k) * hr[max(w - 2, 0)] + k * hr[w - 1]
    for x in range(w):
        sv[x] = off + (-k) * hm[x] + k * hp[x]


# fastmath here only lets LLVM reorder the look-up's few float32 products (~1e-6 DN).
@njit(**_JIT, fastmath=True)
def _shade_calibrated(height, ind, py0, px0, coef, zero, k, off):
    """shade_height_calibrated before its blur, (h, w, 3): the table's change at the slope of height
    (h, w), less the zero-slope value where ind (the window's own indentation) is 0.

    The slope in table coordinates is filter2D's [-k, 0, k] plus off (row u from d/dx, column v from
    d/dy, edges replicated); the look-up is cv2.remap's bilinear one (OpenCV 5, float maps, edges
    replicated), with each cell's corners folded into coef (4, 3, (B-1)^2): c0 + du c1 + dv (c2 + du c3).
    """
    h, w = height.shape
    b = int(round(math.sqrt(coef.shape[2]))) + 1
    out = np.empty((h, w, 3), np.float32)
    z = np.float32(0.0)
    top = np.float32(b - 1)
    su = np.empty(w, np.float32)
    sv = np.empty(w, np.float32)
    z0, z1, z2 = zero[0], zero[1], zero[2]
    for y in range(h):
        _slopes_row(height[y], height[max(y - 1, 0)], height[min(y + 1, h - 1)], k, off, su, sv)
        row, o = ind[py0 + y], out[y]
        for x in range(w):
            u = min(max(su[x], z), top)
            v = min(max(sv[x], z), top)
            i = min(int(u), b - 2)
            j = min(int(v), b - 2)
            du = u - np.float32(i)
            dv = v - np.float32(j)
            p = i * (b - 1) + j
            t0 = coef[0, 0, p] + du * coef[1, 0, p] + dv * (coef[2, 0, p] + du * coef[3, 0, p])
            t1 = coef[0, 1, p] + du * coef[1, 1, p] + dv * (coef[2, 1, p] + du * coef[3, 1, p])
            t2 = coef[0, 2, p] + du * coef[1, 2, p] + dv * (coef[2, 2, p] + du * coef[3, 2, p])
            if row[px0 + x] <= z:
                t0 -= z0
                t1 -= z1
                t2 -= z2
            o[x, 0] = t0
            o[x, 1] = t1
            o[x, 2] = t2
    return out


@njit(**_JIT)
def _shade_analytic(height, k, dirs, affine):
    """shade_height, (h, w, 3): the LED model's change at the normals of height (h, w)."""
    h, w = height.shape
    out = np.empty((h, w, 3), np.float32)
    one = np.float32(1.0)
    z = np.float32(0.0)
    gx = np.empty(w, np.float32)
    gy = np.empty(w, np.float32)
    for y in range(h):
        _slopes_row(height[y], height[max(y - 1, 0)], height[min(y + 1, h - 1)], k, z, gx, gy)
        o = out[y]
        for x in range(w):
            a, b = gx[x], gy[x]
            inv = one / np.sqrt(a * a + b * b + one)
            d0 = max((dirs[0, 0] * a + dirs[0, 1] * b + dirs[0, 2]) * inv, z)
            d1 = max((dirs[1, 0] * a + dirs[1, 1] * b + dirs[1, 2]) * inv, z)
            d2 = max((dirs[2, 0] * a + dirs[2, 1] * b + dirs[2, 2]) * inv, z)
            for c in range(3):
                o[x, c] = affine[c, 0] * d0 + affine[c, 1] * d1 + affine[c, 2] * d2 + affine[c, 3]
    return out


@njit(**_JIT)
def _compose_box(out, bg, noise, diff, y0, y1, x0, x1, oy, ox):
    """out[y0:y1, x0:x1] = clip(rint((background + diff) + noise)); diff (h, w, 3) offset by (oy, ox).
    Rows are walked as flat runs of values so the loop vectorizes."""
    lo, hi = np.float32(0.0), np.float32(255.0)
    n = 3 * (x1 - x0)
    for y in range(y0, y1):
        o = out[y].reshape(-1)[3 * x0:3 * x1]
        b = bg[y].reshape(-1)[3 * x0:3 * x1]
        e = noise[y].reshape(-1)[3 * x0:3 * x1]
        d = diff[y - oy].reshape(-1)[3 * (x0 - ox):3 * (x1 - ox)]
        for i in range(n):
            v = np.rint((b[i] + d[i]) + e[i])
            o[i] = np.uint8(min(max(v, lo), hi))


@njit(**_JIT)
def _contact_centre(ind_c, width, height, f):
    """optics_numpy.contact_centre (indentation-weighted centroid, full-resolution pixels)."""
    h, w = ind_c.shape
    total, su, sv = 0.0, 0.0, 0.0
    for i in range(h):
        for j in range(w):
            a = float(ind_c[i, j])
            total += a
            su += a * j
            sv += a * i
    if total <= 0:
        return (width - 1) / 2.0, (height - 1) / 2.0
    return (su / total + 0.5) * f - 0.5, (sv / total + 0.5) * f - 0.5


@njit(**_JIT)
def _markers(initial, spread, stick, shear_x, shear_y, twist, cx, cy, mm_per_px, bulge, f):
    """optics_numpy.marker_displacement (bulge + stick-weighted shear and twist), (N, 2) float32."""
    n = initial.shape[0]
    h, w = spread.shape
    out = np.empty((n, 2), np.float32)
    coarse_mm = mm_per_px * f
    c, s = math.cos(twist), math.sin(twist)
    for i in range(n):
        px, py = float(initial[i, 0]), float(initial[i, 1])
        u = min(max((px + 0.5) / f - 0.5, 0.0), w - 1.0)
        v = min(max((py + 0.5) / f - 0.5, 0.0), h - 1.0)
        u0 = min(int(math.floor(u)), w - 2) if w > 1 else 0
        v0 = min(int(math.floor(v)), h - 2) if h > 1 else 0
        u1, v1 = min(u0 + 1, w - 1), min(v0 + 1, h - 1)
        du, dv = u - u0, v - v0
        gx = 0.0
        gy = 0.0
        st = 0.0
        for (yy, xx, wt) in ((v0, u0, (1 - du) * (1 - dv)), (v0, u1, du * (1 - dv)),
                             (v1, u0, (1 - du) * dv), (v1, u1, du * dv)):
            # central_gradient with edges replicated, at one coarse cell
            gx += wt * (spread[yy, min(xx + 1, w - 1)] - spread[yy, max(xx - 1, 0)]) / (2 * coarse_mm)
            gy += wt * (spread[min(yy + 1, h - 1), xx] - spread[max(yy - 1, 0), xx]) / (2 * coarse_mm)
            st += wt * stick[yy, xx]
        dx_mm = -bulge * gx + st * shear_x
        dy_mm = -bulge * gy + st * shear_y
        rx, ry = px - cx, py - cy
        out[i, 0] = px + dx_mm / mm_per_px + st * ((c - 1) * rx - s * ry)
        out[i, 1] = py + dy_mm / mm_per_px + st * (s * rx + (c - 1) * ry)
    return out


@njit(**_JIT)
def _draw_dots(out, positions, visible, radius, dot_rgb, bg, noise, diff, y0, y1, x0, x1, oy, ox):
    """Blend antialiased dots over the clean value (background + diff inside the box), add the
    noise, round and clip, as optics_numpy.render_frame does (a later dot wins a shared pixel)."""
    H, W = out.shape[0], out.shape[1]
    r = int(math.ceil(radius + 1))
    one = np.float32(1.0)
    lo, hi = np.float32(0.0), np.float32(255.0)
    for i in range(positions.shape[0]):
        if not visible[i]:
            continue
        fx, fy = positions[i, 0], positions[i, 1]
        cx, cy = int(np.rint(fx)), int(np.rint(fy))
        for py in range(cy - r, cy + r + 1):
            if py < 0 or py >= H:
                continue
            for px in range(cx - r, cx + r + 1):
                if px < 0 or px >= W:
                    continue
                d2 = (px - float(fx)) ** 2 + (py - float(fy)) ** 2
                if d2 >= (radius + 0.5) ** 2:
                    continue
                cov = np.float32(min(radius + 0.5 - math.sqrt(d2), 1.0))
                if cov <= 0:
                    continue
                inside = y0 <= py < y1 and x0 <= px < x1
                for c in range(3):
                    clean = bg[py, px, c] + diff[py - oy, px - ox, c] if inside else bg[py, px, c]
                    v = np.rint(clean * (one - cov) + dot_rgb[c] * cov + noise[py, px, c])
                    out[py, px, c] = np.uint8(min(max(v, lo), hi))


# Only reassociation: the row sums vectorize, while NaN and infinity still propagate into them.
@njit(cache=True, nogil=True, fastmath={"reassoc"})
def _contact_box(ind):
    """(y0, y1, x0, x1) of the pixels > 0, y0 = -1 for none, or y0 = -2 when a value is negative,
    NaN or infinite. A row of values >= 0 holds contact iff its sum is positive."""
    H, W = ind.shape
    y0, y1, x0, x1 = -1, -1, W, 0
    z = np.float32(0.0)
    for y in range(H):
        s = np.float32(0.0)
        neg = np.float32(0.0)
        for x in range(W):
            v = ind[y, x]
            s += v
            neg += v if v < z else z
        if not math.isfinite(s) or neg < z:
            return -2, 0, 0, 0
        if s > z:
            if y0 < 0:
                y0 = y
            y1 = y + 1
            a = 0
            while ind[y, a] <= z:
                a += 1
            e = W - 1
            while ind[y, e] <= z:
                e -= 1
            x0, x1 = min(x0, a), max(x1, e + 1)
    return y0, y1, x0, x1


def _checked(indentation_mm, const: OpticalConstants):
    """The indentation as float32 (H, W) and its contact box (y0 = -1: no contact); a malformed map
    goes through the reference's checks, which raise with their messages."""
    a = np.asarray(indentation_mm)
    if a.ndim == 2 and a.shape == (const.height, const.width) and a.dtype == np.float32 and a.flags.c_contiguous:
        box = _contact_box(a)
        if box[0] != -2:
            return a, box
    a = on.check_indentation(a, const)
    if a.ndim != 2:
        raise on.OpticsInputError("render_frame takes one (H, W) map; use optics_torch.render_batch for batches")
    a = np.ascontiguousarray(a)
    box = _contact_box(a)
    if box[0] == -2:  # finite values whose row sum overflows float32
        raise on.OpticsInputError(f"indentation values up to {float(a.max()):.4g} mm are not an indentation; "
                                  "check the depth capture")
    return a, box


def render_frame(indentation_mm: np.ndarray, const: OpticalConstants, shear_mm=(0.0, 0.0),
                 twist_rad: float = 0.0, noise_index: int = 0, normal_force_n: float = 0.0,
                 shear_force_n=(0.0, 0.0)) -> TactileFrame:
    """optics_numpy.render_frame, fast: the same frame to within the torch twin's tolerance (image
    within 1 digital number on under 1 % of its values, markers within 1e-3 px).

    Raises:
        OpticsInputError: as optics_numpy.render_frame (shape, NaN, negative depth, bad shear).
    """
    ind, box = _checked(indentation_mm, const)
    shear = np.asarray(shear_mm, np.float32)
    if shear.shape != (2,) or not np.isfinite(shear).all() or not math.isfinite(twist_rad):
        raise on.OpticsInputError(f"shear_mm must be 2 finite numbers and twist_rad finite, got {shear_mm!r}, "
                                  f"{twist_rad!r}")
    k = noise_index % len(const.noise_bank)
    if box[0] < 0:
        return on.reference_frame(const, k)
    f = FIELD_DOWNSAMPLE
    H, W = const.height, const.width
    hc, wc = -(-H // f), -(-W // f)
    ind_c, mask_c = _coarse_means(ind, *box, f, hc, wc)
    cy0, cy1, cx0, cx1 = box[0] // f, (box[1] - 1) // f + 1, box[2] // f, (box[3] - 1) // f + 1
    kernels, lengths, weights = const.field_kernel_stack
    spread_c, stick_c = _coarse_fields(ind_c, mask_c, cy0, cy1, cx0, cx1, kernels, lengths, weights,
                                       const.shear_kernel)
    noise = const.noise_bank[k]
    out = const.noisy_background[k].copy()
    y0, y1, x0, x1 = _deformed_box(spread_c, np.float32(FLAT_EPS_MM), f, H, W)
    diff, oy, ox = _NO_DIFF, 0, 0
    if y0 >= 0:
        # The reference's windows: one extra pixel for the central differences and, calibrated, the
        # blur's reach.
        m = 1 + (len(const.calib_blur_kernel) // 2 if const.calib_blur_kernel is not None else 0)
        if const.calibrated:
            y0, y1 = max(y0 - m + 1, 0), min(y1 + m - 1, H)
            x0, x1 = max(x0 - m + 1, 0), min(x1 + m - 1, W)
        py0, py1, px0, px1 = max(y0 - m, 0), min(y1 + m, H), max(x0 - m, 0), min(x1 + m, W)
        height = _height_window(ind, spread_c, py0, py1, px0, px1, f)
        if const.calibrated:
            b = const.calib_table.shape[0]
            kk = np.float32(0.5) * np.float32(b / (2.0 * const.calib_max_slope * const.mm_per_px))
            diff = _shade_calibrated(height, ind, py0, px0, const.calib_bilinear, const.calib_zero, kk,
                                     np.float32(b / 2.0 - 0.5))
            if const.calib_blur_kernel is not None:
                kern = const.calib_blur_kernel
                diff = cv2.sepFilter2D(diff, cv2.CV_32F, kern, kern, borderType=cv2.BORDER_REPLICATE)
        else:
            diff = _shade_analytic(height, np.float32(0.5) / np.float32(const.mm_per_px), const.led_dirs,
                                   const.shade_affine)
        oy, ox = py0, px0
        _compose_box(out, const.background, noise, diff, y0, y1, x0, x1, oy, ox)
    else:
        y0 = y1 = x0 = x1 = 0
    cx, cy = _contact_centre(ind_c, W, H, f)
    current = _markers(const.markers_initial, spread_c, stick_c, float(shear[0]), float(shear[1]),
                       float(twist_rad), cx, cy, float(const.mm_per_px), float(const.bulge_gain), f)
    _draw_dots(out, current, const.markers_visible, float(const.dot_radius_px), const.dot_rgb, const.background,
               noise, diff, y0, y1, x0, x1, oy, ox)
    return TactileFrame(image=out, markers_initial=const.markers_initial, markers_current=current,
                        indentation_mm=ind, contact_mask=ind > 0, normal_force_n=float(normal_force_n),
                        shear_mm=(float(shear[0]), float(shear[1])), twist_rad=float(twist_rad),
                        shear_force_n=(float(shear_force_n[0]), float(shear_force_n[1])))


_NO_DIFF = np.zeros((1, 1, 3), np.float32)

numba.config.CACHE_DIR = _previous_cache_dir  # every kernel above is decorated: the process's own setting again
