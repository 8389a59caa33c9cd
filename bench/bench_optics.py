"""Benchmark (a): the optical model alone, indentation in, image + markers out, 320x240, one core.

    .venv/bin/python bench/bench_optics.py
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bench._common import emit, pin_one_core, timeit  # noqa: E402

pin_one_core()

import numpy as np  # noqa: E402
import torch  # noqa: E402

from tacsim.gelsight import optics_numpy as on  # noqa: E402
from tacsim.gelsight import optics_torch as ot  # noqa: E402
from tacsim.gelsight.config import SensorConfig  # noqa: E402
from tacsim.gelsight.constants import build_constants  # noqa: E402
from tests.tacsim.gelsight.helpers import sphere_indentation  # noqa: E402


def main() -> None:
    cfg = SensorConfig()
    const = build_constants(cfg)
    cases = {
        "sphere_r4_d0.5": sphere_indentation(cfg, 4.0, 0.5),          # a fingertip-sized touch
        "sphere_r5_d1": sphere_indentation(cfg, 5.0, 1.0),
        "sphere_r12_d2": sphere_indentation(cfg, 12.0, 2.0),          # a large contact
        "flat_full_frame": np.full((cfg.height_px, cfg.width_px), 0.5, np.float32),  # worst case
        "no_contact": np.zeros((cfg.height_px, cfg.width_px), np.float32),
    }
    for name, ind in cases.items():
        k = iter(range(10 ** 9))
        s = timeit(lambda: on.render_frame(ind, const, shear_mm=(0.2, 0.0), twist_rad=0.01, noise_index=next(k)))
        emit(f"optics_numpy/{name}", s, resolution="320x240",
             contact_fraction=round(float((ind > 0).mean()), 3))
    tc = ot.TorchConstants.from_numpy(const, "cpu")
    for batch in (1, 16, 64):
        ind = np.repeat(cases["sphere_r5_d1"][None], batch, axis=0)
        t = torch.as_tensor(ind)
        s = timeit(lambda: ot.render_batch(t, tc), min_seconds=2.0, warmup=2, min_iters=3)
        emit(f"optics_torch_cpu/sphere_r5_d1/batch{batch}", s, frames_per_call=batch, resolution="320x240")
    if torch.cuda.is_available():
        tg = ot.TorchConstants.from_numpy(const, "cuda")
        for batch in (64, 256):
            t = torch.as_tensor(np.repeat(cases["sphere_r5_d1"][None], batch, axis=0), device="cuda")

            def run():
                ot.render_batch(t, tg)
                torch.cuda.synchronize()
            s = timeit(run, min_seconds=2.0)
            emit(f"optics_torch_cuda/sphere_r5_d1/batch{batch}", s, frames_per_call=batch, resolution="320x240",
                 device=torch.cuda.get_device_name(0))


if __name__ == "__main__":
    main()
