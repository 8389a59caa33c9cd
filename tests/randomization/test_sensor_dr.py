"""Tactile randomization of the calibrated optics (issue 17, requirement 6): the draws jitter the
real sensor's frame, table contrast, blur and noise, and the range brackets the real sensor."""

import dataclasses
import importlib.util

import numpy as np
import pytest

from randomization.sampling import draw_episode
from randomization.sensor_dr import (CALIBRATION_BLUR_SCALE, CALIBRATION_CONTRAST_SCALE, calibration_jitter,
                                     randomized_sensor_config)
from randomization.specs import RandomizationSpec
from tacsim.gelsight import calibration as cal
from tacsim.gelsight import optics_numpy as on
from tacsim.gelsight.config import SensorConfig
from tacsim.gelsight.constants import build_constants
from tests.tacsim.gelsight.test_calibrated_optics import _known_calibration

HAS_TAXIM = importlib.util.find_spec("taxim") is not None


def _draws(n):
    return [draw_episode(RandomizationSpec(dr=("tactile",)), 3, "t", k).values["tactile"] for k in range(n)]


def test_a_calibrated_sensor_gets_its_frame_table_blur_and_noise_jittered(tmp_path):
    _known_calibration(blur_mm=0.06).save(tmp_path / "c.npz")
    base = SensorConfig().replace(optics=dataclasses.replace(
        SensorConfig().optics, calibration=str(tmp_path / "c.npz"), calibration_channel_scale=(1.0, 2.0, 1.0)))
    v = _draws(1)[0]
    cfg = randomized_sensor_config(base, v)
    o = cfg.optics
    s = np.asarray(v["led_color_scale"]) * v["led_intensity_scale"]
    assert o.calibration_channel_scale == pytest.approx((s[0, 0], 2 * s[1, 1], s[2, 2]))
    assert o.calibration_background_offset == pytest.approx(v["background_offset"])
    k, g = calibration_jitter(v)
    assert CALIBRATION_BLUR_SCALE[0] <= k <= CALIBRATION_BLUR_SCALE[1]
    assert o.calibration_blur_mm == pytest.approx(0.06 * k)
    assert CALIBRATION_CONTRAST_SCALE[0] <= g <= CALIBRATION_CONTRAST_SCALE[1]
    assert o.calibration_gain == pytest.approx(g)
    assert cfg.noise.pixel_sigma == v["pixel_noise"]
    assert randomized_sensor_config(base, v) == cfg  # reproducible from the stored draw
    c0, c1 = build_constants(base), build_constants(cfg)
    assert np.abs(c1.background - c0.background).mean() > 1.0 and np.abs(c1.calib_table - c0.calib_table).max() > 0.5
    # The analytic sensor's calibration fields stay untouched.
    assert randomized_sensor_config(SensorConfig(), v).optics.calibration_blur_mm is None


@pytest.mark.skipif(not HAS_TAXIM, reason="taxim not installed (see requirements.lock)")
def test_the_randomization_brackets_the_real_sensor():
    """Over 32 draws, the held-out real presses' contrast (mean absolute colour change within 1.5
    contact radii, per channel) and the real no-contact frame's mean colour lie inside the range
    the randomized calibrated sensor renders. (The signed mean change does not: press 16's
    annotated centre is 12 px from its imprint's, which no jitter of the optics brackets.)"""
    from tacsim.gelsight.real_frames import load_real_presses
    real = load_real_presses()
    h, w = real.background.shape[:2]
    base = SensorConfig()
    base = base.replace(width_px=w, height_px=h, mm_per_px=real.mm_per_px,
                        optics=dataclasses.replace(base.optics, calibration="taxim:gelsight_mini"),
                        markers=dataclasses.replace(base.markers, rows=0, cols=0),
                        noise=dataclasses.replace(base.noise, bank_size=1))
    yy, xx = np.mgrid[0:h, 0:w]
    presses = tuple(range(16, 24))
    inds = {i: cal.ball_press_indentation((h, w), real.centres_px[i], real.radii_px[i], real.mm_per_px, 2.0)[0]
            for i in presses}
    discs = {i: np.hypot(xx - real.centres_px[i, 0], yy - real.centres_px[i, 1]) < 1.5 * real.radii_px[i]
             for i in presses}
    sim_change, sim_bg = [], []
    for v in _draws(32):
        const = build_constants(randomized_sensor_config(base, v))
        ref = on.reference_frame(const).image.astype(float)
        sim_bg.append(ref.mean(axis=(0, 1)))
        sim_change.append([np.abs(on.render_frame(inds[i], const).image.astype(float) - ref)[discs[i]].mean(axis=0)
                           for i in presses])
    sim_change, sim_bg = np.array(sim_change), np.array(sim_bg)
    bg = real.background.astype(float)
    for k, i in enumerate(presses):
        truth = np.abs(real.presses[i].astype(float) - bg)[discs[i]].mean(axis=0)
        assert np.all(sim_change[:, k].min(axis=0) <= truth) and np.all(truth <= sim_change[:, k].max(axis=0)), \
            (i, truth, sim_change[:, k].min(axis=0), sim_change[:, k].max(axis=0))
    assert np.all(sim_bg.min(axis=0) <= bg.mean(axis=(0, 1))) and np.all(bg.mean(axis=(0, 1)) <= sim_bg.max(axis=0))
