"""Golden-image regression: a fixed indentation map must keep rendering the same image.

If you change the optics on purpose, regenerate with TACSIM_UPDATE_GOLDEN=1 and look at the new
picture before committing it.
"""

import os
from pathlib import Path

import cv2
import numpy as np

from tacsim.gelsight.config import SensorConfig
from tacsim.gelsight.constants import build_constants
from tacsim.gelsight import optics_numpy as on
from tests.tacsim.gelsight.helpers import sphere_indentation

GOLDEN = Path(__file__).parents[2] / "data" / "golden_sphere_shear.png"


def test_golden_image():
    cfg = SensorConfig()
    const = build_constants(cfg)
    ind = sphere_indentation(cfg, 5.0, 1.0, centre_mm=(1.5, -0.5))
    img = on.render_frame(ind, const, shear_mm=(0.3, 0.1), twist_rad=0.02, noise_index=0).image
    if os.environ.get("TACSIM_UPDATE_GOLDEN"):
        cv2.imwrite(str(GOLDEN), img[..., ::-1])
    golden = cv2.imread(str(GOLDEN))[..., ::-1]
    d = np.abs(golden.astype(int) - img.astype(int))
    # Allow last-bit differences between BLAS/OpenCV builds, nothing more.
    assert d.max() <= 1 and (d > 0).mean() < 0.002, (d.max(), (d > 0).mean())
