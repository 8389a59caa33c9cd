# "Real" recordings from one physical sensor, simulated (issue 6, item 5): like sim2real_standin.yaml
# (stiffer gel, brighter and more jittered LEDs, another background, more noise), but with ONE marker
# layout for every episode, outside the pre-training ranges (pitch 2.4 mm, grid turned 7 deg and shifted
# by 0.6 mm in x and y). A real GelSight Mini's dots do not move between recordings; when the layout is redrawn per
# episode, the dots' part of a background-subtracted frame cannot be predicted for an unseen episode
# (BENCHMARKS.md "Policy"). Use with: --dr tactile --spec THIS_FILE.
perturb: []
dr: [tactile]
tactile:
  gel_stiffness_scale: [1.5, 2.0]
  led_intensity_scale: [1.25, 1.45]
  led_color_jitter: 0.25
  background_jitter: 30.0
  marker_pitch_mm: [2.4, 2.4]
  grid_rotation_deg: [7.0, 7.0]
  grid_translation_mm: [0.6, 0.6]
  dot_jitter_mm: [0.0, 0.0]
  dot_dropout: [0.0, 0.0]
  pixel_noise: [3.0, 6.0]
