"""Real-sensor optics as data: a slope-to-RGB table fitted from ball presses (issue 17, requirement 3).

A GelSight image is, to first order, the no-contact frame plus a colour change that depends on the
local slope of the gel surface. Pressing a ball of known radius at a known centre fixes that slope
at every pixel of the contact, so a folder of presses fills a table indexed by the slope (d h / d x,
d h / d y; h the depression, x right, y down, as in `optics_numpy.surface_normals`). Rendering is a
table look-up per pixel.

`Calibration` bundles a table with the no-contact frame and a blur: the sensor YAML names one
(`optics.calibration`: a preset fitted from real frames, or an `.npz` from `tacsim sensor calibrate`)
and the optics shade through it instead of the analytic LEDs.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np


class CalibrationError(ValueError):
    """The presses cannot be fitted (shapes, radii, a contact outside the frame)."""


@dataclass(frozen=True, eq=False)
class GradientTable:
    """RGB change (digital numbers) per slope bin: table[i, j] for d h / d x in bin i, d h / d y in
    bin j, each of `bins` equal bins over [-max_slope, max_slope]; `counts` are the fitted pixels."""

    table: np.ndarray        # (bins, bins, 3) float32
    counts: np.ndarray       # (bins, bins) int64
    max_slope: float

    @property
    def bins(self) -> int:
        return self.table.shape[0]

    def index(self, gx: np.ndarray, gy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bin indices of slopes (clipped to the table's range)."""
        scale = self.bins / (2.0 * self.max_slope)
        ix = np.clip(((np.asarray(gx) + self.max_slope) * scale).astype(np.int64), 0, self.bins - 1)
        iy = np.clip(((np.asarray(gy) + self.max_slope) * scale).astype(np.int64), 0, self.bins - 1)
        return ix, iy

    def shade(self, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
        """RGB change (..., 3) for slope maps (...)."""
        ix, iy = self.index(gx, gy)
        return self.table[ix, iy]


def ball_slopes(shape: tuple[int, int], centre_px, contact_radius_px: float, ball_radius_px: float):
    """Slopes (d h / d x, d h / d y) of a ball's imprint and the mask of the contact disc.

    Inside the contact the gel follows the ball: h = sqrt(R^2 - r^2) - const, so
    d h / d x = -(x - cx) / sqrt(R^2 - r^2) (same for y)."""
    if not 0 < contact_radius_px < ball_radius_px:
        raise CalibrationError(f"contact radius {contact_radius_px} px must be positive and below the ball's "
                               f"{ball_radius_px} px")
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    dx, dy = xx - centre_px[0], yy - centre_px[1]
    r2 = dx * dx + dy * dy
    mask = r2 < contact_radius_px ** 2
    root = np.sqrt(np.maximum(ball_radius_px ** 2 - r2, 1e-12))
    return -dx / root, -dy / root, mask


def fit_gradient_table(background: np.ndarray, presses: np.ndarray, centres_px: np.ndarray,
                       contact_radii_px: np.ndarray, ball_radius_px: float, bins: int = 64,
                       max_slope: float | None = None) -> GradientTable:
    """Mean (press - background) per slope bin over every press's contact disc.

    Args:
        background: (H, W, 3) no-contact frame; presses: (N, H, W, 3) frames of the same sensor.
        centres_px: (N, 2) contact centres (x, y); contact_radii_px: (N,) contact radii.
        ball_radius_px: the ball's radius in pixels (mm / mm_per_px).
        bins: bins per slope axis; max_slope: the table's range (default: the steepest slope any
            press reaches, at its contact's rim).
    Bins no press reached hold the nearest fitted bin's value (counts 0).
    """
    bg = np.asarray(background, np.float64)
    presses = np.asarray(presses)
    if presses.ndim != 4 or presses.shape[1:] != bg.shape or bg.ndim != 3 or bg.shape[2] != 3:
        raise CalibrationError(f"presses must be (N, H, W, 3) matching the background {bg.shape}, got {presses.shape}")
    centres_px = np.asarray(centres_px, np.float64).reshape(-1, 2)
    contact_radii_px = np.asarray(contact_radii_px, np.float64).reshape(-1)
    if not len(presses) == len(centres_px) == len(contact_radii_px) or len(presses) == 0:
        raise CalibrationError("need as many centres and radii as presses, and at least one press")
    if max_slope is None:
        a = float(contact_radii_px.max())
        max_slope = a / np.sqrt(ball_radius_px ** 2 - a * a) if a < ball_radius_px else 10.0
    sums = np.zeros((bins * bins, 3))
    counts = np.zeros(bins * bins, np.int64)
    empty = GradientTable(np.zeros((bins, bins, 3), np.float32), counts.reshape(bins, bins), float(max_slope))
    for img, c, a in zip(presses, centres_px, contact_radii_px):
        gx, gy, mask = ball_slopes(bg.shape[:2], c, a, ball_radius_px)
        if not mask.any():
            raise CalibrationError(f"the contact at {tuple(c)} (radius {a} px) lies outside the frame")
        ix, iy = empty.index(gx[mask], gy[mask])
        flat = ix * bins + iy
        diff = img.astype(np.float64)[mask] - bg[mask]
        for ch in range(3):
            sums[:, ch] += np.bincount(flat, diff[:, ch], minlength=bins * bins)
        counts += np.bincount(flat, minlength=bins * bins)
    table = np.zeros((bins * bins, 3))
    filled = counts > 0
    table[filled] = sums[filled] / counts[filled, None]
    if not filled.all():
        # Nearest fitted bin (in bin units) for the rest: the rim beyond the steepest press.
        ii, jj = np.divmod(np.arange(bins * bins), bins)
        fi, fj = ii[filled], jj[filled]
        for k in np.flatnonzero(~filled):
            table[k] = table[filled][np.argmin((fi - ii[k]) ** 2 + (fj - jj[k]) ** 2)]
    return GradientTable(table.reshape(bins, bins, 3).astype(np.float32), counts.reshape(bins, bins), float(max_slope))


def render_ball(background: np.ndarray, table: GradientTable, centre_px, contact_radius_px: float,
                ball_radius_px: float) -> np.ndarray:
    """The frame of a ball press through the table: background + table[slope] inside the contact."""
    bg = np.asarray(background, np.float64)
    gx, gy, mask = ball_slopes(bg.shape[:2], centre_px, contact_radius_px, ball_radius_px)
    out = bg.copy()
    out[mask] += table.shade(gx[mask], gy[mask])
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


# --- The calibrated optical mode (issue 17, requirement 3) ---------------------------------------

# Presets built at run time from a package's real frames: name -> (sensor folder in `taxim`, ball
# radius mm, presses fitted). The ball is Taxim's calibration indenter, 4.00 mm in diameter
# (`ball_radius = 4.00/2` in Robo-Touch/Taxim, Basics/sensorParams.py, beside pixmm = 0.0295 and
# numBins = 125, the values its GelSight Mini files carry). Presses 16-23 are held out for the
# fidelity benchmark (bench/bench_realism.py).
PRESETS = {"taxim:gelsight_mini": ("gelsight_mini", 2.0, tuple(range(16)))}
CALIBRATION_VERSION = 1


@dataclass(frozen=True, eq=False)
class Calibration:
    """A real sensor's optics as data: its no-contact frame and its slope-to-RGB table.

    Rendering (optics_numpy.shade_height_calibrated): background + blur(table[slope] - (1 - c) *
    table[0]), c = 1 inside the contact. Inside a ball's contact the gel follows the ball, so the
    table holds the real change at each slope, including the change at zero slope (a real gel
    pressed flat darkens, ~25 DN in green on the GelSight Mini); outside the contact the flat-gel
    value is taken off so an untouched gel is exactly the background.
    """

    background: np.ndarray      # (H, W, 3) float32, RGB, the no-contact frame
    table: GradientTable
    mm_per_px: float            # scale of the frames it was fitted on
    blur_mm: float              # Gaussian sigma applied to the colour change
    ball_radius_mm: float
    source: str                 # where the frames came from

    def save(self, path: str | Path) -> Path:
        """Write the documented `.npz` format (docs/sensor.md, "Calibrated optics")."""
        path = Path(path)
        if path.suffix != ".npz":
            raise CalibrationError(f"a calibration is an .npz file, got {path}; name it e.g. {path.stem}.npz")
        meta = {"version": CALIBRATION_VERSION, "mm_per_px": self.mm_per_px, "blur_mm": self.blur_mm,
                "ball_radius_mm": self.ball_radius_mm, "max_slope": self.table.max_slope, "source": self.source}
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(tmp, background=self.background.astype(np.float32), table=self.table.table,
                            counts=self.table.counts, meta=np.array(json.dumps(meta)))
        tmp.replace(path)
        return path


def load_calibration(path: str | Path) -> Calibration:
    """Read a calibration `.npz` (written by Calibration.save / `tacsim sensor calibrate`).

    Raises:
        FileNotFoundError: no such file.
        CalibrationError: the file is not a tacsim calibration (keys, shapes, version).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"calibration {path} not found; make one with `tacsim sensor calibrate` "
                                f"or name a preset ({', '.join(PRESETS)})")
    try:
        with np.load(path, allow_pickle=False) as z:
            background, table, counts = z["background"], z["table"], z["counts"]
            meta = json.loads(str(z["meta"]))
    except (KeyError, ValueError, OSError) as exc:
        raise CalibrationError(f"{path} is not a tacsim calibration (.npz with background, table, counts, "
                               f"meta): {exc}") from None
    if meta.get("version") != CALIBRATION_VERSION:
        raise CalibrationError(f"{path} has calibration format version {meta.get('version')!r}, this tacsim "
                               f"reads {CALIBRATION_VERSION}; refit it with `tacsim sensor calibrate`")
    if background.ndim != 3 or background.shape[2] != 3 or table.ndim != 3 or table.shape[0] != table.shape[1] \
            or table.shape[2] != 3:
        raise CalibrationError(f"{path}: background must be (H, W, 3) and table (B, B, 3), got "
                               f"{background.shape} and {table.shape}")
    return Calibration(background=background.astype(np.float32),
                       table=GradientTable(table.astype(np.float32), counts.astype(np.int64), float(meta["max_slope"])),
                       mm_per_px=float(meta["mm_per_px"]), blur_mm=float(meta["blur_mm"]),
                       ball_radius_mm=float(meta["ball_radius_mm"]), source=str(meta["source"]))


def lookup_bilinear(table: np.ndarray, max_slope: float, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of a (B, B, 3) table between bin centres at slopes (gx, gy) -> (..., 3);
    slopes beyond the table's range take its edge value. float32."""
    b = table.shape[0]
    scale = np.float32(b / (2.0 * max_slope))
    u = np.clip((np.asarray(gx, np.float32) + np.float32(max_slope)) * scale - 0.5, 0, b - 1)
    v = np.clip((np.asarray(gy, np.float32) + np.float32(max_slope)) * scale - 0.5, 0, b - 1)
    u0 = np.minimum(u.astype(np.int64), b - 2)
    v0 = np.minimum(v.astype(np.int64), b - 2)
    du, dv = (u - u0)[..., None], (v - v0)[..., None]
    t00, t01 = table[u0, v0], table[u0, v0 + 1]
    t10, t11 = table[u0 + 1, v0], table[u0 + 1, v0 + 1]
    return (t00 * (1 - dv) + t01 * dv) * (1 - du) + (t10 * (1 - dv) + t11 * dv) * du


def _ball_render_error(cal_bg, table, presses, centres, radii, ball_px, sigma_px) -> float:
    """Mean absolute error (DN) over 1.5 contact radii of the ideal-geometry render (the blur fit)."""
    import cv2
    zero = lookup_bilinear(table.table, table.max_slope, np.zeros(1), np.zeros(1))[0]
    errs = []
    for img, c, a in zip(presses, centres, radii):
        r = int(np.ceil(1.5 * a + 3 * sigma_px + 2))
        x0, y0 = max(int(c[0]) - r, 0), max(int(c[1]) - r, 0)
        x1, y1 = min(int(c[0]) + r + 1, cal_bg.shape[1]), min(int(c[1]) + r + 1, cal_bg.shape[0])
        gx, gy, mask = ball_slopes((y1 - y0, x1 - x0), (c[0] - x0, c[1] - y0), a, ball_px)
        diff = lookup_bilinear(table.table, table.max_slope, gx * mask, gy * mask) - (~mask)[..., None] * zero
        if sigma_px > 0:
            diff = cv2.GaussianBlur(diff.astype(np.float32), (0, 0), sigma_px, borderType=cv2.BORDER_REPLICATE)
        out = np.clip(np.rint(cal_bg[y0:y1, x0:x1] + diff), 0, 255)
        yy, xx = np.mgrid[y0:y1, x0:x1]
        near = np.hypot(xx - c[0], yy - c[1]) < 1.5 * a
        errs.append(np.abs(out - img[y0:y1, x0:x1])[near].mean())
    return float(np.mean(errs))


def _smooth_background(background: np.ndarray, presses: np.ndarray, centres, radii,
                       grid_px=(0.0, 1.0, 2.0, 3.0, 5.0)) -> tuple[np.ndarray, float]:
    """The no-contact frame with its own pixel noise averaged out (the simulator adds its noise from
    the bank): the Gaussian sigma on `grid_px` that best predicts the presses away from their
    contacts (beyond 3 contact radii)."""
    import cv2
    h, w = background.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    far = [np.hypot(xx - c[0], yy - c[1]) > 3 * a for c, a in zip(centres, radii)]
    if not all(f.any() for f in far):
        return background, 0.0  # no far field to judge by (a contact covers the frame)
    best = None
    for s in grid_px:
        bg = cv2.GaussianBlur(background, (0, 0), s, borderType=cv2.BORDER_REPLICATE) if s > 0 else background
        err = float(np.mean([np.abs(p[f] - np.rint(bg[f])).mean() for p, f in zip(presses, far)]))
        if best is None or err < best[0]:
            best = (err, bg, s)
    return best[1], best[2]


def fit_calibration(background: np.ndarray, presses: np.ndarray, centres_px: np.ndarray,
                    contact_radii_px: np.ndarray, ball_radius_mm: float, mm_per_px: float, bins: int = 63,
                    blur_grid_px=(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0), source: str = "") -> Calibration:
    """Fit a Calibration from ball presses: the table (fit_gradient_table, odd bins so that slope 0
    is a bin centre), the no-contact frame with its pixel noise smoothed away (_smooth_background),
    and the narrowest blur that renders the presses' neighbourhoods (1.5 contact radii) within 1 %
    of the best.

    Args:
        background, presses, centres_px, contact_radii_px: as fit_gradient_table (pixels, RGB).
        ball_radius_mm, mm_per_px: the indenter and the frames' scale.
        blur_grid_px: candidate blur sigmas (pixels of the frames).
    Raises:
        CalibrationError: bad geometry or shapes (see fit_gradient_table).
    """
    if not (isinstance(ball_radius_mm, (int, float)) and ball_radius_mm > 0 and mm_per_px > 0):
        raise CalibrationError(f"ball radius and mm per pixel must be positive, got {ball_radius_mm!r}, {mm_per_px!r}")
    if bins % 2 == 0 or bins < 3:
        raise CalibrationError(f"bins must be odd and at least 3 (slope 0 at a bin centre), got {bins}")
    ball_px = ball_radius_mm / mm_per_px
    table = fit_gradient_table(background, presses, centres_px, contact_radii_px, ball_px, bins=bins)
    centres = np.asarray(centres_px, float).reshape(-1, 2)
    radii = np.asarray(contact_radii_px, float).reshape(-1)
    pr = np.asarray(presses, np.float32)
    bg, _ = _smooth_background(np.asarray(background, np.float32), pr, centres, radii)
    errors = {s: _ball_render_error(bg, table, pr, centres, radii, ball_px, s) for s in sorted(blur_grid_px)}
    # The narrowest blur within 1 % of the best: a wider one costs render time for nothing.
    sigma_px = next(s for s, e in errors.items() if e <= 1.01 * min(errors.values()))
    return Calibration(background=bg, table=table, mm_per_px=float(mm_per_px), blur_mm=float(sigma_px * mm_per_px),
                       ball_radius_mm=float(ball_radius_mm), source=source)


def find_contacts(background: np.ndarray, presses: np.ndarray, threshold_dn: float = 50.0):
    """Contact centres (N, 2) and radii (N,) found in ball presses: the largest connected region
    where the summed absolute change over the channels exceeds `threshold_dn`, its centroid and the
    radius of a disc of its area. A start for presses without annotations (annotated discs are
    better: the change fades at the rim). On the `taxim` GelSight Mini presses, 50 DN finds radii
    1.01x the annotated ones on average (20 DN: 1.47x) and centres 5-7 px from the annotations
    (mean |dx|, |dy| 5.1, 6.6).

    Raises:
        CalibrationError: a press shows no change above the threshold.
    """
    import cv2
    bg = np.asarray(background, np.float32)
    centres, radii = [], []
    for i, img in enumerate(np.asarray(presses)):
        diff = cv2.GaussianBlur(np.abs(img.astype(np.float32) - bg).sum(axis=2), (0, 0), 2.0)
        mask = (diff > threshold_dn).astype(np.uint8)
        n, labels, stats, cents = cv2.connectedComponentsWithStats(mask)
        if n < 2:
            raise CalibrationError(f"press {i} shows no change above {threshold_dn} DN from the no-contact frame; "
                                   f"pass its centre and radius in contacts.csv")
        k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        centres.append(cents[k])
        radii.append(float(np.sqrt(stats[k, cv2.CC_STAT_AREA] / np.pi)))
    return np.array(centres, np.float64), np.array(radii, np.float64)


@lru_cache(maxsize=4)
def _preset(name: str) -> Calibration:
    """The preset's fit: from tacsim's cache when a fit of the same frames by the same code is there (the fit
    takes ~1.2 s, paid by every process that renders touch: each factory worker, each `retouch`), else fitted
    now and cached (``$TACSIM_CACHE_DIR/calibrations``). A cache file that does not load is fitted again."""
    path = _preset_cache_path(name)
    if path.is_file():
        try:
            return load_calibration(path)
        except (CalibrationError, OSError):
            pass
    cal = _fit_preset(name)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        # A name of this process's own, then renamed: concurrent workers never write one file, and a killed
        # writer leaves no half file under the cache's name.
        tmp = cal.save(path.with_name(f".{os.getpid()}-{path.name}"))
        tmp.replace(path)
    except OSError:
        pass  # a read-only cache: fit in every process, as before
    return cal


def _fit_preset(name: str) -> Calibration:
    from tacsim.gelsight.real_frames import load_real_presses
    sensor, ball_mm, fitted = PRESETS[name]
    d = load_real_presses(sensor)
    idx = list(fitted)
    return fit_calibration(d.background, d.presses[idx], d.centres_px[idx], d.radii_px[idx], ball_mm, d.mm_per_px,
                           source=f"{name} presses {idx[0]}-{idx[-1]} ({d.source})")


def _preset_cache_path(name: str) -> Path:
    """Keyed by content: the preset's entry, the real frames' bytes and the sources of the fit, so new frames or
    a changed fit never serve an old table."""
    import hashlib

    from assets.files import cache_home
    from tacsim.gelsight.real_frames import taxim_calib_dir
    h = hashlib.sha256(json.dumps([name, PRESETS[name], CALIBRATION_VERSION]).encode())
    here = Path(__file__).resolve().parent
    for src in ("calibration.py", "real_frames.py"):
        h.update((here / src).read_bytes())
    for f in sorted(p for p in taxim_calib_dir(PRESETS[name][0]).rglob("*") if p.is_file()):
        h.update(f.name.encode() + f.read_bytes())
    return cache_home() / "calibrations" / f"{name.replace(':', '-')}-{h.hexdigest()[:16]}.npz"


@lru_cache(maxsize=8)
def _load_cached(path: str, mtime_ns: int) -> Calibration:
    return load_calibration(path)


def resolve_calibration(spec: str) -> Calibration:
    """A calibration by name: a preset (``taxim:gelsight_mini``, fitted at first use from the
    installed package's real presses 0-15, then cached in the process) or an `.npz` path.

    Raises:
        RealFramesMissing: a preset whose package is not installed (the message names the install).
        FileNotFoundError, CalibrationError: a path that is missing or not a calibration.
    """
    if spec in PRESETS:
        return _preset(spec)
    if ":" in spec and not Path(spec).exists() and spec.split(":")[0] in {p.split(":")[0] for p in PRESETS}:
        raise CalibrationError(f"unknown calibration preset {spec!r}; presets: {', '.join(PRESETS)}")
    p = Path(spec)
    if not p.is_file():
        raise FileNotFoundError(f"calibration {spec} not found; make one with `tacsim sensor calibrate` "
                                f"or name a preset ({', '.join(PRESETS)})")
    return _load_cached(str(p.resolve()), p.stat().st_mtime_ns)


def ball_press_indentation(shape: tuple[int, int], centre_px, contact_radius_px: float, mm_per_px: float,
                           ball_radius_mm: float) -> tuple[np.ndarray, float]:
    """A ball's penetration into a flat gel (H, W) in mm, pressed until its contact disc has the
    given radius: depth d = R - sqrt(R^2 - a^2). Returns (indentation, d)."""
    a = contact_radius_px * mm_per_px
    if not 0 < a < ball_radius_mm:
        raise CalibrationError(f"contact radius {a:.3f} mm must be positive and below the ball's {ball_radius_mm} mm")
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    r2 = ((xx - centre_px[0]) ** 2 + (yy - centre_px[1]) ** 2) * mm_per_px ** 2
    depth = ball_radius_mm - np.sqrt(ball_radius_mm ** 2 - a * a)
    cap = ball_radius_mm - np.sqrt(np.maximum(ball_radius_mm ** 2 - r2, 0.0))
    ind = np.clip(depth - np.where(r2 < ball_radius_mm ** 2, cap, ball_radius_mm), 0, None)
    return ind.astype(np.float32), float(depth)


# --- A folder of presses (the `tacsim sensor calibrate` input) -----------------------------------

PRESS_FOLDER_BACKGROUND = "background.png"
PRESS_FOLDER_CONTACTS = "contacts.csv"
_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


@dataclass(frozen=True, eq=False)
class PressFolder:
    background: np.ndarray      # (H, W, 3) uint8 RGB
    presses: np.ndarray         # (N, H, W, 3) uint8 RGB
    names: tuple[str, ...]
    centres_px: np.ndarray      # (N, 2)
    radii_px: np.ndarray        # (N,)
    found: tuple[bool, ...]     # True where the contact was found, not given


def read_press_folder(folder: str | Path, threshold_dn: float = 50.0) -> PressFolder:
    """Read `background.png` (the no-contact frame) and every other image of `folder` (the presses,
    by name), and the contacts from `contacts.csv` (header ``file,x_px,y_px,radius_px``) where it
    lists a press; the others are found (find_contacts).

    Raises:
        FileNotFoundError: no folder, no background.png, or no press image.
        CalibrationError: images of different sizes, a malformed contacts.csv, a press with no change.
    """
    import csv

    import cv2
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"--frames {folder} is not a folder; it must hold {PRESS_FOLDER_BACKGROUND} "
                                f"(the no-contact frame) and the press images")

    def read(p: Path) -> np.ndarray:
        img = cv2.imread(str(p), cv2.IMREAD_COLOR)
        if img is None:
            raise CalibrationError(f"{p} is not a readable image")
        return img[..., ::-1].copy()

    bg_path = folder / PRESS_FOLDER_BACKGROUND
    if not bg_path.is_file():
        raise FileNotFoundError(f"{bg_path} not found: the folder needs the no-contact frame as "
                                f"{PRESS_FOLDER_BACKGROUND}")
    names = sorted(p.name for p in folder.iterdir()
                   if p.suffix.lower() in _IMAGE_SUFFIXES and p.name != PRESS_FOLDER_BACKGROUND)
    if not names:
        raise FileNotFoundError(f"{folder} holds no press image beside {PRESS_FOLDER_BACKGROUND}")
    background = read(bg_path)
    images = [read(folder / n) for n in names]
    wrong = [n for n, im in zip(names, images) if im.shape != background.shape]
    if wrong:
        raise CalibrationError(f"every press must have the background's size {background.shape[:2]}; "
                               f"{', '.join(wrong[:5])} differ")
    presses = np.stack(images)
    given: dict[str, tuple[float, float, float]] = {}
    csv_path = folder / PRESS_FOLDER_CONTACTS
    if csv_path.is_file():
        with csv_path.open(newline="") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames is None or not {"file", "x_px", "y_px", "radius_px"} <= set(reader.fieldnames):
                raise CalibrationError(f"{csv_path} needs the header file,x_px,y_px,radius_px")
            for row in reader:
                try:
                    given[row["file"]] = (float(row["x_px"]), float(row["y_px"]), float(row["radius_px"]))
                except (TypeError, ValueError):
                    raise CalibrationError(f"{csv_path}: row {row} must hold numbers") from None
        unknown = sorted(set(given) - set(names))
        if unknown:
            raise CalibrationError(f"{csv_path} lists files not in the folder: {', '.join(unknown[:5])}")
    centres = np.zeros((len(names), 2))
    radii = np.zeros(len(names))
    missing = [i for i, n in enumerate(names) if n not in given]
    if missing:
        c, r = find_contacts(background, presses[missing], threshold_dn)
        centres[missing], radii[missing] = c, r
    for i, n in enumerate(names):
        if n in given:
            centres[i], radii[i] = given[n][:2], given[n][2]
    return PressFolder(background=background, presses=presses, names=tuple(names), centres_px=centres,
                       radii_px=radii, found=tuple(n not in given for n in names))


def write_press_folder(folder: str | Path, background: np.ndarray, presses: np.ndarray, centres_px, radii_px,
                       names=None) -> Path:
    """Write presses in the folder format read_press_folder reads (PNG, RGB, contacts.csv)."""
    import cv2
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    names = names or [f"press_{i:03d}.png" for i in range(len(presses))]
    cv2.imwrite(str(folder / PRESS_FOLDER_BACKGROUND), np.ascontiguousarray(np.asarray(background)[..., ::-1]))
    lines = ["file,x_px,y_px,radius_px"]
    for n, img, c, r in zip(names, presses, centres_px, radii_px):
        cv2.imwrite(str(folder / n), np.ascontiguousarray(np.asarray(img)[..., ::-1]))
        lines.append(f"{n},{float(c[0])},{float(c[1])},{float(r)}")
    (folder / PRESS_FOLDER_CONTACTS).write_text("\n".join(lines) + "\n")
    return folder
