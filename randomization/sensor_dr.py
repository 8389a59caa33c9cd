"""Apply a tactile draw to a SensorConfig (the optics read everything from the config)."""

from __future__ import annotations

import dataclasses

import numpy as np

from tacsim.gelsight.config import LedConfig, SensorConfig

# Calibrated optics: the blur of the colour change and the table's contrast are scaled by factors
# drawn uniformly in these ranges, from a stream seeded by the draw's own noise_seed (so they are
# reproducible from the stored draw, and the spec, its hash and existing draws stay as they were).
# 0.6-1.5 of the fitted blur spans a sharper and a softer gel than the real one. The contrast range
# brackets the real presses the preset was fitted on: their contrast (mean absolute change within
# 1.5 contact radii) is 0.60-1.24 of the nominal render's, per channel (BENCHMARKS.md, "Realism").
CALIBRATION_BLUR_SCALE = (0.6, 1.5)
CALIBRATION_CONTRAST_SCALE = (0.55, 1.3)


def calibration_jitter(tactile: dict) -> tuple[float, float]:
    """(blur scale, contrast scale) of a calibrated sensor for one tactile draw."""
    r = np.random.default_rng([int(tactile["noise_seed"]), 17])
    return float(r.uniform(*CALIBRATION_BLUR_SCALE)), float(r.uniform(*CALIBRATION_CONTRAST_SCALE))


def randomized_sensor_config(base: SensorConfig, tactile: dict | None) -> SensorConfig:
    """The sensor config for one episode; `tactile` is EpisodeDraw.values['tactile'] (or None)."""
    if not tactile:
        return base
    g = base.gel
    # One stiffer or softer gel: the engine's penalty, the shear stiffness and the foundation modulus the
    # sensor's normal force is computed from all scale together.
    k = tactile["gel_stiffness_scale"]
    gel = dataclasses.replace(g, contact_stiffness_n_per_m=g.contact_stiffness_n_per_m * k,
                              shear_stiffness_n_per_mm=g.shear_stiffness_n_per_mm * k,
                              foundation_modulus_mpa=g.foundation_modulus_mpa * k)
    o = base.optics
    scale = np.asarray(tactile["led_color_scale"]) * tactile["led_intensity_scale"]
    leds = tuple(LedConfig(tuple(np.clip(np.asarray(led.color) * scale[i], 0, None).tolist()), led.direction)
                 for i, led in enumerate(o.leds))
    bg = tuple(np.clip(np.asarray(o.background_rgb) + np.asarray(tactile["background_offset"]), 0, 255).tolist())
    optics = dataclasses.replace(o, leds=leds, background_rgb=bg)
    if o.calibration is not None:
        # The same draws jitter a real sensor's table and frame: each channel's contrast by its own
        # LED group's colour scale (the red LEDs light the red channel) times the intensity, the
        # frame by the background offset; blur and overall contrast by calibration_jitter.
        from tacsim.gelsight.calibration import resolve_calibration
        blur = resolve_calibration(o.calibration).blur_mm if o.calibration_blur_mm is None else o.calibration_blur_mm
        blur_scale, contrast = calibration_jitter(tactile)
        own = np.diag(np.asarray(tactile["led_color_scale"])) * tactile["led_intensity_scale"]
        optics = dataclasses.replace(
            optics, calibration_gain=float(o.calibration_gain * contrast),
            calibration_channel_scale=tuple(float(c * s) for c, s in zip(o.calibration_channel_scale, own)),
            calibration_background_offset=tuple(float(b + x) for b, x in zip(o.calibration_background_offset,
                                                                              tactile["background_offset"])),
            calibration_blur_mm=float(blur * blur_scale))
    m = base.markers
    pitch = tactile["marker_pitch_mm"]
    markers = dataclasses.replace(m, pitch_mm=pitch, grid_rotation_deg=tactile["grid_rotation_deg"],
                                  grid_offset_mm=tuple(tactile["grid_offset_mm"]),
                                  dot_jitter_mm=tactile["dot_jitter_mm"], dot_dropout=tactile["dot_dropout"],
                                  layout_seed=tactile["layout_seed"],
                                  dot_radius_mm=min(m.dot_radius_mm, 0.45 * pitch))
    noise = dataclasses.replace(base.noise, pixel_sigma=tactile["pixel_noise"], seed=tactile["noise_seed"])
    return dataclasses.replace(base, gel=gel, optics=optics, markers=markers, noise=noise)
