"""The fused fast path (optics_fast) renders the numpy reference's frame within the torch twin's
stated tolerance, in both optical modes, at the sensor's size and at one that is not a multiple of
the coarse grid, for contacts inside, at the edge of and filling the frame; it refuses what the
reference refuses; the sensor renders through it."""

import dataclasses
import importlib.util

import numpy as np
import pytest

from tacsim.gelsight import calibration as cal
from tacsim.gelsight import optics_fast as of
from tacsim.gelsight import optics_numpy as on
from tacsim.gelsight.config import SensorConfig, load_sensor_config
from tacsim.gelsight.constants import build_constants
from tests.tacsim.gelsight.helpers import sphere_indentation
from tests.tacsim.gelsight.test_optics_torch import MAX_DN, MAX_FRACTION, MAX_MARKER_PX

HAS_TAXIM = importlib.util.find_spec("taxim") is not None


def _known_calibration(h: int, w: int, mm_per_px: float) -> cal.Calibration:
    """A smooth, asymmetric table (slopes saturate its edges here) and a vignetted background."""
    bins, max_slope = 31, 0.8
    c = (np.arange(bins) + 0.5) / bins * 2 * max_slope - max_slope
    gx, gy = np.meshgrid(c, c, indexing="ij")
    t = np.stack([60 * gx + 10 * gy + 5, 25 * gx * gy - 30 * gy - 20, -45 * gx + 35 * gy + 15 * gx * gx], axis=-1)
    yy, xx = np.mgrid[0:h, 0:w]
    r = np.hypot(xx - w / 2, yy - h / 2) / (w / 2)
    bg = np.stack([150 - 40 * r, 115 - 10 * r, 145 - 70 * r], axis=-1)
    return cal.Calibration(background=bg.astype(np.float32),
                           table=cal.GradientTable(t.astype(np.float32), np.ones((bins, bins), np.int64), max_slope),
                           mm_per_px=mm_per_px, blur_mm=0.12, ball_radius_mm=2.0, source="test")


def _jittered(cfg: SensorConfig) -> SensorConfig:
    return cfg.replace(markers=dataclasses.replace(cfg.markers, dot_jitter_mm=0.3, dot_dropout=0.2, layout_seed=4))


@pytest.fixture(scope="module")
def sensors(tmp_path_factory):
    """name -> (config, constants): analytic and calibrated, native size and an odd one."""
    folder = tmp_path_factory.mktemp("calib")
    base = SensorConfig()
    out = {"analytic": base, "analytic_odd_jitter": _jittered(base.replace(width_px=150, height_px=113))}
    for name, (w, h) in {"calibrated_known": (320, 240), "calibrated_known_odd": (150, 113)}.items():
        path = _known_calibration(h, w, base.mm_per_px).save(folder / f"{name}.npz")
        out[name] = base.replace(width_px=w, height_px=h,
                                 optics=dataclasses.replace(base.optics, calibration=str(path)))
    if HAS_TAXIM:
        out["shipped"] = load_sensor_config()  # the default sensor: the taxim preset
    return {k: (cfg, build_constants(cfg)) for k, cfg in out.items()}


def _cases(cfg):
    w, h = cfg.width_px * cfg.mm_per_px, cfg.height_px * cfg.mm_per_px
    return {
        "sphere_r5_d1": (sphere_indentation(cfg, 5.0, 1.0), (0.2, 0.0), 0.01, 0),
        "sphere_r4_d0.6_off_centre": (sphere_indentation(cfg, 4.0, 0.6, (3.0, -2.0)), (0.3, -0.2), 0.05, 3),
        "sphere_r8_d1.8": (sphere_indentation(cfg, 8.0, 1.8, (-4.0, 1.0)), (-0.5, 0.1), -0.08, 5),
        "at_the_corner": (sphere_indentation(cfg, 3.0, 0.5, (-w / 2 + 0.5, -h / 2 + 0.4)), (0.1, 0.1), 0.02, 1),
        "past_the_far_edge": (sphere_indentation(cfg, 6.0, 1.2, (w / 2, h / 4)), (0.0, 0.3), -0.03, 2),
        "tiny_touch": (sphere_indentation(cfg, 2.0, 0.005), (0.0, 0.0), 0.0, 6),
        "flat_full_frame": (np.full((cfg.height_px, cfg.width_px), 0.5, np.float32), (0.1, 0.0), 0.0, 7),
        "no_contact": (np.zeros((cfg.height_px, cfg.width_px), np.float32), (0.0, 0.0), 0.0, 4),
    }


@pytest.mark.parametrize("sensor", ["analytic", "analytic_odd_jitter", "calibrated_known", "calibrated_known_odd",
                                    pytest.param("shipped", marks=pytest.mark.skipif(not HAS_TAXIM, reason="taxim"))])
def test_fast_path_renders_the_reference_frame_within_the_stated_tolerance(sensors, sensor):
    cfg, const = sensors[sensor]
    for name, (ind, shear, twist, k) in _cases(cfg).items():
        ref = on.render_frame(ind, const, shear_mm=shear, twist_rad=twist, noise_index=k, normal_force_n=1.5,
                              shear_force_n=(0.1, -0.2))
        fast = of.render_frame(ind, const, shear_mm=shear, twist_rad=twist, noise_index=k, normal_force_n=1.5,
                               shear_force_n=(0.1, -0.2))
        d = np.abs(fast.image.astype(int) - ref.image.astype(int))
        assert fast.image.dtype == np.uint8 and fast.image.shape == ref.image.shape
        assert d.max() <= MAX_DN and (d > 0).mean() < MAX_FRACTION, (name, d.max(), (d > 0).mean())
        assert fast.markers_current.dtype == np.float32
        assert np.abs(fast.markers_current - ref.markers_current).max() < MAX_MARKER_PX, name
        assert np.array_equal(fast.markers_initial, ref.markers_initial)
        assert np.array_equal(fast.indentation_mm, ref.indentation_mm)
        assert np.array_equal(fast.contact_mask, ref.contact_mask), name
        assert (fast.normal_force_n, fast.shear_mm, fast.twist_rad, fast.shear_force_n) == \
            (ref.normal_force_n, ref.shear_mm, ref.twist_rad, ref.shear_force_n)
    # Far tighter than the tolerance in practice: the typical contact differs on a handful of values.
    ind, shear, twist, k = _cases(cfg)["sphere_r5_d1"]
    d = of.render_frame(ind, const, shear, twist, k).image.astype(int) - \
        on.render_frame(ind, const, shear, twist, k).image.astype(int)
    assert (d != 0).mean() < 1e-3


def test_no_contact_is_the_reference_frame_exactly(sensors):
    cfg, const = sensors["calibrated_known"]
    f = of.render_frame(np.zeros((cfg.height_px, cfg.width_px), np.float32), const, noise_index=3)
    assert np.array_equal(f.image, const.reference_images[3]) and not f.in_contact


def test_other_dtypes_and_layouts_render_like_float32(sensors):
    cfg, const = sensors["analytic"]
    ind = sphere_indentation(cfg, 5.0, 1.0)
    want = of.render_frame(ind, const).image
    assert np.array_equal(of.render_frame(ind.astype(np.float64), const).image, want)
    assert np.array_equal(of.render_frame(np.asfortranarray(ind), const).image, want)


def test_fast_path_refuses_what_the_reference_refuses(sensors):
    cfg, const = sensors["analytic"]
    good = sphere_indentation(cfg, 5.0, 1.0)
    bad = {"shape": np.zeros((10, 10), np.float32), "NaN": np.where(good > 0, np.nan, 0).astype(np.float32),
           ">= 0 mm": -good, "inf": np.where(good > 0, np.inf, 0).astype(np.float32)}
    for what, ind in bad.items():
        with pytest.raises(on.OpticsInputError) as ref_err:
            on.render_frame(ind, const)
        with pytest.raises(on.OpticsInputError) as fast_err:
            of.render_frame(ind, const)
        assert str(fast_err.value) == str(ref_err.value), what
    with pytest.raises(on.OpticsInputError, match="one \\(H, W\\) map"):
        of.render_frame(np.stack([good, good]), const)
    with pytest.raises(on.OpticsInputError, match="shear_mm"):
        of.render_frame(good, const, shear_mm=(np.nan, 0.0))
    with pytest.raises(on.OpticsInputError, match="not an indentation"):
        of.render_frame(np.full_like(good, 3e38), const)


def test_the_sensor_renders_through_the_fast_path():
    from tacsim.gelsight import sensor

    assert sensor.render_frame is of.render_frame
