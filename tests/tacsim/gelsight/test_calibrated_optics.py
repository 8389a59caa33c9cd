"""The calibrated optical mode (issue 17, requirements 3 and 7): a calibration as data (save, load,
YAML), the sensor rendering through it (numpy and torch agree), a fit of frames the mode rendered
recovering its table, real presses landing where the real ones are, and the errors when the real
frames are missing."""

import dataclasses
import importlib.util

import numpy as np
import pytest
import torch

from tacsim.gelsight import calibration as cal
from tacsim.gelsight import optics_numpy as on
from tacsim.gelsight import optics_torch as ot
from tacsim.gelsight import real_frames as rf
from tacsim.gelsight.config import SensorConfig, SensorConfigError, load_sensor_config
from tacsim.gelsight.constants import build_constants
from tests.tacsim.gelsight.helpers import sphere_indentation

HAS_TAXIM = importlib.util.find_spec("taxim") is not None
H, W, SCALE, BALL_MM = 120, 160, 0.03, 2.0   # a small frame at the real sensor's scale


def _known_calibration(blur_mm=0.0, bins=31, max_slope=1.2) -> cal.Calibration:
    """A smooth, asymmetric colour response and a vignetted background, as a real sensor has."""
    c = (np.arange(bins) + 0.5) / bins * 2 * max_slope - max_slope
    gx, gy = np.meshgrid(c, c, indexing="ij")
    t = np.stack([60 * gx + 10 * gy + 5, 25 * gx * gy - 30 * gy - 20, -45 * gx + 35 * gy + 15 * gx * gx], axis=-1)
    yy, xx = np.mgrid[0:H, 0:W]
    r = np.hypot(xx - W / 2, yy - H / 2) / (W / 2)
    bg = np.stack([150 - 40 * r, 115 - 10 * r, 145 - 70 * r], axis=-1)
    return cal.Calibration(background=bg.astype(np.float32),
                           table=cal.GradientTable(t.astype(np.float32), np.ones((bins, bins), np.int64), max_slope),
                           mm_per_px=SCALE, blur_mm=blur_mm, ball_radius_mm=BALL_MM, source="test")


def _sensor(path, **optics) -> SensorConfig:
    base = SensorConfig()
    return base.replace(width_px=W, height_px=H, mm_per_px=SCALE,
                        optics=dataclasses.replace(base.optics, calibration=str(path), **optics),
                        markers=dataclasses.replace(base.markers, rows=0, cols=0),
                        noise=dataclasses.replace(base.noise, pixel_sigma=0.0, bank_size=1))


def test_save_load_round_trip_and_bad_files(tmp_path):
    c = _known_calibration(blur_mm=0.05)
    back = cal.load_calibration(c.save(tmp_path / "c.npz"))
    assert np.array_equal(back.background, c.background) and np.array_equal(back.table.table, c.table.table)
    assert (back.mm_per_px, back.blur_mm, back.ball_radius_mm, back.table.max_slope) == (SCALE, 0.05, BALL_MM, 1.2)
    with pytest.raises(cal.CalibrationError, match="an .npz file"):
        c.save(tmp_path / "c.yaml")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(cal.CalibrationError, match="not a tacsim calibration"):
        cal.load_calibration(tmp_path / "other.npz")
    with pytest.raises(FileNotFoundError, match="tacsim sensor calibrate"):
        cal.resolve_calibration(str(tmp_path / "missing.npz"))
    with pytest.raises(cal.CalibrationError, match="unknown calibration preset"):
        cal.resolve_calibration("taxim:digit")


def test_yaml_names_a_calibration_beside_it_and_checks_the_fields(tmp_path):
    _known_calibration().save(tmp_path / "mine.npz")
    cfg = SensorConfig().replace(optics=dataclasses.replace(SensorConfig().optics, calibration="mine.npz"))
    cfg.save_yaml(tmp_path / "s.yaml")
    loaded = load_sensor_config(tmp_path / "s.yaml")
    assert loaded.optics.calibration == str(tmp_path / "mine.npz")
    assert build_constants(loaded).calibrated
    with pytest.raises(SensorConfigError, match="calibration_gain"):
        dataclasses.replace(SensorConfig().optics, calibration_gain=-1.0)
    with pytest.raises(SensorConfigError, match="calibration_channel_scale"):
        dataclasses.replace(SensorConfig().optics, calibration_channel_scale=(1.0, 1.0))


def test_untouched_gel_is_the_calibration_background_resampled_to_the_sensor(tmp_path):
    c = _known_calibration()
    c.save(tmp_path / "c.npz")
    same = build_constants(_sensor(tmp_path / "c.npz"))
    assert np.allclose(same.background, c.background, atol=1e-3)  # same size and scale: the frame itself
    assert np.array_equal(on.reference_frame(same).image, np.rint(c.background).astype(np.uint8))
    # The native GelSight Mini (0.0634 mm/px, 320 x 240) sees a wider field: its centre is the
    # frame's centre (its 2 x 2 centre spans 4.2 frame pixels of a cone: within 1.5 DN; 3 px off
    # centre would miss by more), the edges replicate the frame's edge.
    native = SensorConfig().replace(optics=dataclasses.replace(
        SensorConfig().optics, calibration=str(tmp_path / "c.npz"), calibration_background_offset=(5.0, 0.0, -5.0)))
    bg = build_constants(native).background
    centre = c.background[H // 2 - 1:H // 2 + 1, W // 2 - 1:W // 2 + 1].mean(axis=(0, 1))
    assert np.allclose(bg[119:121, 159:161].mean(axis=(0, 1)), centre + [5, 0, -5], atol=1.5)
    assert np.allclose(bg[0, 0], c.background[0, 0] + [5, 0, -5], atol=1e-3)


def test_torch_twin_agrees_in_the_calibrated_mode(tmp_path):
    """Same stated tolerance as the analytic mode: within 1 DN on under 1 % of the pixels."""
    _known_calibration(blur_mm=0.06).save(tmp_path / "c.npz")
    cfg = SensorConfig().replace(optics=dataclasses.replace(SensorConfig().optics, calibration=str(tmp_path / "c.npz")))
    const = build_constants(cfg)
    tc = ot.TorchConstants.from_numpy(const, "cpu")
    inds = [sphere_indentation(cfg, 4.0, 0.6, (1.0, -0.5)), sphere_indentation(cfg, 6.0, 1.2, (-7.0, 4.0))]
    images, markers = ot.render_batch(torch.as_tensor(np.stack(inds)), tc)
    for k, ind in enumerate(inds):
        f = on.render_frame(ind, const)
        d = np.abs(images[k].numpy().astype(int) - f.image.astype(int))
        assert d.max() <= 1 and (d > 0).mean() < 0.01
        assert np.abs(markers[k].numpy() - f.markers_current).max() < 1e-3
        assert np.abs(f.image.astype(int) - on.reference_frame(const).image.astype(int)).max() > 30  # it shades


def test_fitting_frames_the_calibrated_mode_rendered_recovers_its_table(tmp_path):
    """Round trip through the sensor: ball presses rendered by the calibrated optics (no blur, no
    noise) and fitted from their centres and radii give the table back where presses cover it.
    Inside 0.6 of the steepest slope, measured: 0.29 DN mean, 99 % of the bins within 2.4 DN. The
    steeper bins hold only rim pixels, whose rendered slopes are the gel's (the surface leaves the
    ball at the contact's edge and central differences straddle it): within 0.8, 2.4 DN mean."""
    truth = _known_calibration()
    truth.save(tmp_path / "truth.npz")
    const = build_constants(_sensor(tmp_path / "truth.npz"))
    rng = np.random.default_rng(0)
    centres = np.stack([rng.uniform(55, W - 55, 14), rng.uniform(45, H - 45, 14)], axis=1)
    radii = rng.uniform(22, 38, 14)
    frames = np.stack([on.render_frame(cal.ball_press_indentation((H, W), c, a, SCALE, BALL_MM)[0], const).image
                       for c, a in zip(centres, radii)])
    fit = cal.fit_calibration(np.rint(truth.background), frames, centres, radii, BALL_MM, SCALE, bins=31)
    a = radii.max()
    assert fit.table.max_slope == pytest.approx(a / np.sqrt((BALL_MM / SCALE) ** 2 - a * a))
    # Compare at the fitted bins' slopes (the fit's range is the presses' steepest slope, not 1.2).
    c = (np.arange(31) + 0.5) / 31 * 2 * fit.table.max_slope - fit.table.max_slope
    gx, gy = np.meshgrid(c, c, indexing="ij")
    expect = cal.lookup_bilinear(truth.table.table, truth.table.max_slope, gx, gy)
    inner = (fit.table.counts >= 20) & (np.hypot(gx, gy) < 0.6 * fit.table.max_slope)
    assert inner.sum() > 200
    err = np.abs(fit.table.table - expect)[inner]
    assert err.mean() < 0.5 and np.quantile(err, 0.99) < 3.0
    assert fit.blur_mm <= 1.0 * SCALE  # frames without blur fit (almost) none
    assert np.abs(fit.background - np.rint(truth.background)).mean() < 0.5


def test_a_wrong_ball_radius_does_not_recover_it(tmp_path):
    truth = _known_calibration()
    truth.save(tmp_path / "truth.npz")
    const = build_constants(_sensor(tmp_path / "truth.npz"))
    centres, radii = np.array([[80.0, 60.0], [70.0, 55.0]]), np.array([35.0, 30.0])
    frames = np.stack([on.render_frame(cal.ball_press_indentation((H, W), c, a, SCALE, BALL_MM)[0], const).image
                       for c, a in zip(centres, radii)])
    good = cal.fit_calibration(truth.background, frames, centres, radii, BALL_MM, SCALE, bins=31)
    bad = cal.fit_calibration(truth.background, frames, centres, radii, 1.4 * BALL_MM, SCALE, bins=31)
    def err(fit):
        return cal._ball_render_error(truth.background, fit.table, frames.astype(np.float32), centres, radii,
                                      BALL_MM / SCALE, 0.0)
    assert err(bad) > err(good) + 1.0


def test_press_folder_round_trip(tmp_path):
    truth = _known_calibration()
    truth.save(tmp_path / "truth.npz")
    const = build_constants(_sensor(tmp_path / "truth.npz"))
    centres, radii = np.array([[80.0, 60.0], [60.0, 50.0]]), np.array([35.0, 30.0])
    frames = np.stack([on.render_frame(cal.ball_press_indentation((H, W), c, a, SCALE, BALL_MM)[0], const).image
                       for c, a in zip(centres, radii)])
    bg = np.rint(truth.background).astype(np.uint8)
    cal.write_press_folder(tmp_path / "f", bg, frames, centres, radii)
    back = cal.read_press_folder(tmp_path / "f")
    assert np.array_equal(back.presses, frames) and np.array_equal(back.background, bg)
    assert np.allclose(back.centres_px, centres) and not any(back.found)
    (tmp_path / "f" / "contacts.csv").unlink()
    found = cal.read_press_folder(tmp_path / "f", threshold_dn=10.0)
    assert all(found.found) and np.abs(found.centres_px - centres).max() < 3.0


@pytest.mark.skipif(not HAS_TAXIM, reason="taxim not installed (see requirements.lock)")
@pytest.mark.parametrize("press", [16, 20, 23])
def test_a_rendered_press_lands_at_the_real_press_centre_and_radius(press):
    real = rf.load_real_presses()
    h, w = real.background.shape[:2]
    base = SensorConfig()
    cfg = base.replace(width_px=w, height_px=h, mm_per_px=real.mm_per_px,
                       optics=dataclasses.replace(base.optics, calibration="taxim:gelsight_mini"),
                       markers=dataclasses.replace(base.markers, rows=0, cols=0))
    const = build_constants(cfg)
    c, a = real.centres_px[press], real.radii_px[press]
    ind, depth = cal.ball_press_indentation((h, w), c, a, real.mm_per_px, cal.PRESETS["taxim:gelsight_mini"][1])
    f = on.render_frame(ind, const)
    yy, xx = np.mgrid[0:h, 0:w]
    m = f.contact_mask
    assert np.hypot(xx[m].mean() - c[0], yy[m].mean() - c[1]) < 2.0
    assert abs(np.sqrt(m.sum() / np.pi) - a) < 2.0
    # The image changes inside that disc, as the real press does (the change's own centroid is not
    # the centre: the table's colours are asymmetric, 3-6 px off on presses 16-23).
    change = np.abs(f.image.astype(float) - on.reference_frame(const).image.astype(float)).sum(axis=2)
    r = np.hypot(xx - c[0], yy - c[1])
    assert change[r < a].mean() > 10 * change[r > 2 * a].mean()
    real_change = np.abs(real.presses[press].astype(float) - real.background.astype(float)).sum(axis=2)
    assert change[r < a].mean() == pytest.approx(real_change[r < a].mean(), rel=0.5)


def test_the_preset_without_the_package_names_the_install(monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "taxim" else real(name, *a))
    cal._preset.cache_clear()
    cfg = SensorConfig().replace(optics=dataclasses.replace(SensorConfig().optics, calibration="taxim:gelsight_mini"))
    with pytest.raises(rf.RealFramesMissing, match=r"pip install --no-deps taxim==1\.4\.1"):
        build_constants(cfg)
    cal._preset.cache_clear()


def test_the_preset_fit_is_cached_on_disk_and_equals_a_fresh_fit(monkeypatch, tmp_path):
    """Every process that renders touch used to refit the preset (~1.2 s: each factory worker, each retouch);
    the fit is now kept in tacsim's cache, keyed by the frames and the fitting code, and a bad file is refit."""
    monkeypatch.setenv("TACSIM_CACHE_DIR", str(tmp_path))
    cal._preset.cache_clear()
    try:
        first = cal.resolve_calibration("taxim:gelsight_mini")
        path = cal._preset_cache_path("taxim:gelsight_mini")
        assert path.parent == tmp_path / "calibrations" and path.is_file()
        fresh = cal._fit_preset("taxim:gelsight_mini")
        cal._preset.cache_clear()
        loaded = cal.resolve_calibration("taxim:gelsight_mini")
        for c in (first, loaded):
            assert np.array_equal(c.background, fresh.background) and np.array_equal(c.table.table, fresh.table.table)
            assert (c.mm_per_px, c.blur_mm, c.table.max_slope, c.source) == \
                (fresh.mm_per_px, fresh.blur_mm, fresh.table.max_slope, fresh.source)
        path.write_bytes(b"not a calibration")
        cal._preset.cache_clear()
        again = cal.resolve_calibration("taxim:gelsight_mini")
        assert np.array_equal(again.table.table, fresh.table.table)
        assert np.array_equal(cal.load_calibration(path).table.table, fresh.table.table), "the bad file was replaced"
    finally:
        cal._preset.cache_clear()
