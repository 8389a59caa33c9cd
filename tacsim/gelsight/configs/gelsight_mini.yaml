# GelSight Mini (tracker gel), as data. Units are in the field names.
# Sources: GelSight Mini datasheet (320x240 output at 25 fps, 0.0634 mm/px); marker layout of the
# vendor's tracker demo (7 x 9 dots, ~2 mm pitch). Gel thickness is not published: peers use 4-5 mm.
name: gelsight_mini
width_px: 320
height_px: 240
mm_per_px: 0.0634
gel:
  thickness_mm: 4.0
  # Elastic spread of the indentation: a pyramid of Gaussians (sigma in mm, weight). The surface
  # follows the object inside the contact and falls off softly outside it, as real elastomer does.
  kernel_sigmas_mm: [0.25, 0.6, 1.2]
  kernel_weights: [0.5, 0.3, 0.2]
  # PyBullet's gel (issue 17): a penalty stiffness per contact point (N/m) and its damping (N s/m)
  # cannot follow contact area, so with compliance "foundation" the sensor feeds back, at each read,
  # PyBullet's summed normal force on the gel against the foundation force below, moving the
  # stiffness (damping with its square root) until they agree within 5 %: the values here are where
  # each new contact starts. The range bounds it: 1 kN/m lets a 4 mm sphere follow the cap law from
  # 0.13 mm (0.08 N); 100 kN/m is twice what the whole window pressed flat on PyBullet's four corner
  # points needs (48 kN/m). "penalty": the stiffness stays fixed (tacsim before this change; a
  # sphere then sank 1 mm at 20 N where the model says 7.2 N). docs/sensor.md, "Gel mechanics".
  # "foundation" is the default since 2026-12-20: a held part's imprint is as steady as with the
  # penalty (PegInHole expert in free space, seeds 0 / 1: reported force sd 0.09 / 0.12 N against
  # 0.10 / 0.12 N), the experts keep >= 90 %, and the CMP's contact claims hold on a 60-episode corpus
  # in 3 of 3 training seeds (BENCHMARKS "The CMP claims on the larger corpus"); on the 2-episode
  # corpus of tests/policy/test_claims_factory.py its sigma claim holds only with "penalty".
  contact_stiffness_n_per_m: 20000.0
  contact_damping_n_s_per_m: 50.0
  compliance: foundation
  compliance_range_n_per_m: [1000.0, 100000.0]
  # The gel's friction coefficient; PyBullet multiplies it by the object's.
  friction: 1.0
  # Tangential stiffness of the layer (N/mm; a thin bonded layer has about G * area / thickness):
  # the tangential load the gel carries shears it by load / this, up to friction * normal load.
  shear_stiffness_n_per_mm: 2.0
  # The sensor's normal force: an elastic foundation, pressure = modulus * indentation / thickness,
  # integrated over the indented area (2.5 MPa / 4 mm = 0.625 N/mm^3). The vendor's hint (about
  # 80 N for a 0.5 mm flat press across the 20.3 x 15.2 mm window) gives 2.1 MPa; Shore 00-55
  # silicone (E about 0.4 MPa by Gent's relation at Shore A 10-12) confined as a bonded
  # incompressible layer (E (1 + 2 S^2), shape factor S 0.6-1.1) gives 0.7-1.4 MPa.
  foundation_modulus_mpa: 2.5
optics:
  # The real GelSight Mini's look (issue 17): its no-contact frame and a slope-to-RGB table fitted at
  # first use from the ball presses 0-15 that the PyPI package `taxim` ships (docs/sensor.md
  # "Calibrated optics"). On the held-out presses 16-23 it has 1.52 DN frame / 15.9 DN in-contact
  # error against the analytic LEDs' 24.4 / 59.5 (BENCHMARKS.md "Realism"). Remove the line (or set
  # null) for the analytic model below, which needs no package.
  calibration: taxim:gelsight_mini
  # The analytic model (used without a calibration). Three LED groups around the gel. Direction: unit vector from the surface toward the light
  # (x right, y down in image coordinates, z out of the gel); colour in [0, 1] per channel.
  leds:
    - {color: [1.0, 0.15, 0.1], direction: [-0.866, 0.5, 0.55]}
    - {color: [0.1, 1.0, 0.2], direction: [0.866, 0.5, 0.55]}
    - {color: [0.15, 0.2, 1.0], direction: [0.0, -1.0, 0.55]}
  ambient: 0.25
  # How strongly normals change the image (digital numbers per unit of shading change).
  shading_gain: 180.0
  # Flat-gel image: base colour (0-255, RGB) with a radial vignette toward the edges.
  background_rgb: [118.0, 122.0, 128.0]
  vignette: 0.18
markers:
  rows: 7
  cols: 9
  pitch_mm: 2.0
  dot_radius_mm: 0.25
  dot_rgb: [25.0, 25.0, 30.0]
  # Marker motion: outward bulge per mm of spread indentation gradient, and how far shear and twist
  # reach beyond the contact (Gaussian sigma of the stick region's spread).
  bulge_gain: 0.6
  shear_spread_sigma_mm: 1.5
  # Grid placement (randomization hooks): rotation and offset of the whole grid.
  grid_rotation_deg: 0.0
  grid_offset_mm: [0.0, 0.0]
noise:
  pixel_sigma: 1.5
  bank_size: 8
  seed: 0
# The depth camera may render below the output resolution and be upsampled: rendering dominates
# cost on a CPU (lavapipe: ~20 ms at 320x240, ~4.6 ms at 160x120).
depth_render_scale: 0.5
