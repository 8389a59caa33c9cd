# Sensor randomization of the sim corpus that stands in for "real" GelSight recordings in the
# sim-to-real test (issue 6, item 5): ranges disjoint from, or wider than, the defaults the
# pre-training corpus is drawn from (stiffer gel, brighter and more jittered LEDs, another
# background, coarser markers, more noise and dropout). Use with: --dr tactile --spec THIS_FILE.
perturb: []
dr: [tactile]
tactile:
  gel_stiffness_scale: [1.5, 2.0]
  led_intensity_scale: [1.25, 1.45]
  led_color_jitter: 0.25
  background_jitter: 30.0
  marker_pitch_mm: [2.3, 2.6]
  grid_rotation_deg: [-10.0, 10.0]
  grid_translation_mm: [-1.0, 1.0]
  dot_jitter_mm: [0.1, 0.2]
  dot_dropout: [0.05, 0.15]
  pixel_noise: [3.0, 6.0]
