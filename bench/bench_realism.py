"""Fidelity on real GelSight Mini frames (issue 17, requirement 2), and the speeds beside it.

For each of the 24 real ball presses the `taxim` package ships (480 x 640, 0.0295 mm/px, a 4 mm
ball), render the same ball at the same centre and depth at the same size and scale, and compare
with the real frame:

- floor: the real no-contact frame used as the prediction;
- analytic: tacsim's LED model (the shipped YAML's optics, resized to the real frame);
- calibrated: tacsim's calibrated mode, the `taxim:gelsight_mini` preset (fitted on presses 0-15);
- taxim: Taxim's own renderer through the installed package (jax backend, no shadow). Its output
  channels are flipped back to the package's stored order (its renderer flips the no-contact frame
  and its table "from BGR"); `taxim_offset_removed` also subtracts its no-contact render so that
  its flat gel is the real no-contact frame (its zero-slope table entry is applied everywhere).

Depth: the ball sinks d = R - sqrt(R^2 - a^2) for the annotated contact radius a, so every
renderer's contact disc is the annotated one. No markers (the real gel has none), no pixel noise.
Measures: mean absolute error (DN, over the three channels) over the frame and inside the contact
disc, and SSIM (grey levels, Gaussian window sigma 1.5 px, the usual constants) averaged over the
disc of 1.5 contact radii. Presses 0-15 fitted the calibration; 16-23 are held out.

Speed: frames per second on one core (this process pinned to one core; jax's threads with it), the
real frame's size for all and tacsim's native 320 x 240 too.

    PYTHONPATH=/path/to/jax .venv/bin/python bench/bench_realism.py [--figure docs/images/realism.png]

Taxim's jax backend needs `jax` (not a tacsim dependency): install it anywhere on PYTHONPATH.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bench._common import emit, pin_one_core, timeit  # noqa: E402

pin_one_core()

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from tacsim.gelsight import optics_numpy as on  # noqa: E402
from tacsim.gelsight.calibration import PRESETS  # noqa: E402
from tacsim.gelsight.config import resolve_sensor_config  # noqa: E402
from tacsim.gelsight.constants import build_constants  # noqa: E402
from tacsim.gelsight.real_frames import load_real_presses, taxim_calib_dir  # noqa: E402

PRESET = "taxim:gelsight_mini"
BALL_MM = PRESETS[PRESET][1]
FITTED = list(PRESETS[PRESET][2])


def ssim_map(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """SSIM of two grey images (Wang et al. 2004: Gaussian window sigma 1.5, K1 0.01, K2 0.03, L 255)."""
    a, b = a.astype(np.float64), b.astype(np.float64)
    g = lambda x: cv2.GaussianBlur(x, (11, 11), 1.5)  # noqa: E731
    ma, mb = g(a), g(b)
    va, vb, cov = g(a * a) - ma * ma, g(b * b) - mb * mb, g(a * b) - ma * mb
    c1, c2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2
    return ((2 * ma * mb + c1) * (2 * cov + c2)) / ((ma * ma + mb * mb + c1) * (va + vb + c2))


def grey(img: np.ndarray) -> np.ndarray:
    return img.astype(np.float64) @ np.array([0.299, 0.587, 0.114])


def ball_indentation(shape, centre_px, contact_radius_px, mm_per_px, ball_mm):
    """Penetration (mm) of a ball of radius ball_mm whose contact disc has the given radius."""
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    r2 = ((xx - centre_px[0]) ** 2 + (yy - centre_px[1]) ** 2) * mm_per_px ** 2
    a = contact_radius_px * mm_per_px
    depth = ball_mm - np.sqrt(ball_mm ** 2 - a * a)
    cap = ball_mm - np.sqrt(np.maximum(ball_mm ** 2 - r2, 0.0))
    return np.clip(depth - np.where(r2 < ball_mm ** 2, cap, ball_mm), 0, None).astype(np.float32), depth, r2


def sensor_at(real, calibration: str | None):
    """The shipped sensor at the real frame's size and scale, marker-less and noise-free."""
    base = resolve_sensor_config()
    h, w = real.background.shape[:2]
    return base.replace(width_px=w, height_px=h, mm_per_px=real.mm_per_px,
                        optics=dataclasses.replace(base.optics, calibration=calibration),
                        markers=dataclasses.replace(base.markers, rows=0, cols=0),
                        noise=dataclasses.replace(base.noise, pixel_sigma=0.0, bank_size=1))


def make_taxim():
    try:
        from taxim import CALIB_GELSIGHT_MINI
        from taxim.taxim_jax import TaximJax
    except ImportError as exc:
        print(f"# Taxim's jax backend cannot be imported ({exc}); install jax on PYTHONPATH to run it",
              file=sys.stderr)
        return None
    t = TaximJax(calib_folder=CALIB_GELSIGHT_MINI)

    def render(height_map_mm):
        img = np.asarray(t.render(height_map_mm.astype(np.float32), with_shadow=False))
        # Back to the package's stored channel order (its renderer flips f0 and the table).
        return np.clip(np.rint(img[..., ::-1] * 255.0), 0, 255)
    return render


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--figure", default=None, help="write real | tacsim calibrated | tacsim analytic | Taxim PNG")
    ap.add_argument("--speed-seconds", type=float, default=1.5)
    args = ap.parse_args()

    real = load_real_presses()
    shape = real.background.shape[:2]
    analytic = build_constants(sensor_at(real, None))
    calibrated = build_constants(sensor_at(real, PRESET))
    taxim = make_taxim()
    taxim_flat = taxim(np.full(shape, 5.0)) if taxim else None
    bg = real.background.astype(np.float64)
    rows, tiles = [], []
    for i in range(len(real)):
        c, a = real.centres_px[i], real.radii_px[i]
        ind, depth, r2 = ball_indentation(shape, c, a, real.mm_per_px, BALL_MM)
        preds = {"floor": bg,
                 "analytic": on.render_frame(ind, analytic).image.astype(np.float64),
                 "calibrated": on.render_frame(ind, calibrated).image.astype(np.float64)}
        if taxim:
            # Taxim's height map: the object's distance to the gel's top (mm), <= 0 in contact.
            hm = np.where(r2 < BALL_MM ** 2, BALL_MM - np.sqrt(np.maximum(BALL_MM ** 2 - r2, 0)), BALL_MM) - depth
            preds["taxim"] = taxim(hm)
            preds["taxim_offset_removed"] = np.clip(preds["taxim"] - taxim_flat + bg, 0, 255)
        truth = real.presses[i].astype(np.float64)
        r = np.sqrt(r2) / real.mm_per_px
        disc, near = r < a, r < 1.5 * a
        g_truth = grey(truth)
        for name, p in preds.items():
            err = np.abs(p - truth)
            rows.append({"press": i, "model": name, "mae_frame": float(err.mean()),
                         "mae_contact": float(err[disc].mean()),
                         "ssim_contact": float(ssim_map(grey(p), g_truth)[near].mean()),
                         "depth_mm": round(float(depth), 3), "radius_px": float(a)})
        if args.figure and i in (16, 19, 21, 23):
            y0, x0 = int(c[1]) - 90, int(c[0]) - 120
            crop = lambda im: np.clip(im, 0, 255).astype(np.uint8)[y0:y0 + 180, x0:x0 + 240]  # noqa: E731
            row = [crop(truth), crop(preds["calibrated"]), crop(preds["analytic"])]
            if taxim:
                row.append(crop(preds["taxim"]))
            tiles.append(np.concatenate(row, axis=1))

    models = list(dict.fromkeys(r["model"] for r in rows))
    print("| model | presses | MAE frame (DN) | MAE in contact (DN) | SSIM near contact |")
    print("|---|---|---|---|---|")
    for m in models:
        for label, sel in (("0-15 (fit)", set(FITTED)), ("16-23 (held out)", set(range(16, 24)))):
            rs = [r for r in rows if r["model"] == m and r["press"] in sel]
            print(f"| {m} | {label} | {np.mean([r['mae_frame'] for r in rs]):.2f} | "
                  f"{np.mean([r['mae_contact'] for r in rs]):.2f} | {np.mean([r['ssim_contact'] for r in rs]):.3f} |")
    print(json.dumps({"per_press": rows}))

    # Speed, one core, the same run: the held-out press 16 at the real frame's size.
    ind, depth, r2 = ball_indentation(shape, real.centres_px[16], real.radii_px[16], real.mm_per_px, BALL_MM)
    for name, const in (("analytic", analytic), ("calibrated", calibrated)):
        s = timeit(lambda: on.render_frame(ind, const), min_seconds=args.speed_seconds)
        emit(f"realism/tacsim_{name}/640x480", s, resolution="640x480")
    native = resolve_sensor_config()
    native_cal = native.replace(optics=dataclasses.replace(native.optics, calibration=PRESET))
    for name, cfg in (("analytic", native), ("calibrated", native_cal)):
        const = build_constants(cfg)
        ind_n, _, _ = ball_indentation((cfg.height_px, cfg.width_px), ((cfg.width_px - 1) / 2, (cfg.height_px - 1) / 2),
                                       real.radii_px[16] * real.mm_per_px / cfg.mm_per_px, cfg.mm_per_px, BALL_MM)
        k = iter(range(10 ** 9))
        s = timeit(lambda: on.render_frame(ind_n, const, noise_index=next(k)), min_seconds=args.speed_seconds)
        emit(f"realism/tacsim_{name}/320x240_markers", s, resolution="320x240")
    if taxim:
        hm = np.where(r2 < BALL_MM ** 2, BALL_MM - np.sqrt(np.maximum(BALL_MM ** 2 - r2, 0)), BALL_MM) - depth
        s = timeit(lambda: taxim(hm), min_seconds=max(args.speed_seconds, 3.0), warmup=2, min_iters=3)
        emit("realism/taxim_jax_no_shadow/640x480", s, resolution="640x480", calib=str(taxim_calib_dir()))
    if args.figure and tiles:
        Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
        labels = ["real GelSight Mini", "tacsim calibrated", "tacsim analytic"] + (["Taxim (package)"] if taxim else [])
        header = np.full((26, tiles[0].shape[1], 3), 255, np.uint8)
        for k, text in enumerate(labels):
            cv2.putText(header, text, (240 * k + 8, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
        cv2.imwrite(args.figure, np.concatenate([header, *tiles], axis=0)[..., ::-1])
        print(f"# wrote {args.figure}: rows presses 16, 19, 21, 23; columns real | tacsim calibrated | "
              f"tacsim analytic{' | Taxim' if taxim else ''}")


if __name__ == "__main__":
    main()
