# The default tactile randomization with the marker layout held fixed (one physical sensor): gel, LEDs,
# background and noise are still drawn per episode. Used to measure how much of a background-subtracted
# frame the per-episode marker layouts make unpredictable (BENCHMARKS.md "Policy", reconstruction bounds).
# Use with: --dr tactile --spec THIS_FILE.
perturb: []
dr: [tactile]
tactile:
  marker_pitch_mm: [2.0, 2.0]
  grid_rotation_deg: [0.0, 0.0]
  grid_translation_mm: [0.0, 0.0]
  dot_jitter_mm: [0.0, 0.0]
  dot_dropout: [0.0, 0.0]
