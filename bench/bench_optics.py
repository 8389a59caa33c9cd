"""Benchmark (a): the optical model alone, indentation in, image + markers out, 320x240, one core.

    .venv/bin/python bench/bench_optics.py [--rounds 3] [--seconds 1.5]

The numpy reference (optics_numpy.render_frame) and the fast path (optics_fast.render_frame) are
timed in alternation, `--rounds` times each, in the default sensor (`resolve_sensor_config()`: the
shipped YAML, calibrated optics; rows `.../calibrated/...`) and then its analytic variant (the same
config without `optics.calibration`; rows `.../analytic/...`, skipped with `--only calibrated`), so a machine whose load changes during the run affects both alike. Each line carries the
wall-clock frames/s and the frames/s per CPU second (what the call costs one core when other
processes share it; `cpu_share` is their ratio).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bench._common import emit, pin_one_core, timeit, timeit_cpu  # noqa: E402

pin_one_core()

import numpy as np  # noqa: E402
import torch  # noqa: E402

from tacsim.gelsight import optics_fast as of  # noqa: E402
from tacsim.gelsight import optics_numpy as on  # noqa: E402
from tacsim.gelsight import optics_torch as ot  # noqa: E402
from tacsim.gelsight.config import resolve_sensor_config  # noqa: E402
from tacsim.gelsight.constants import build_constants  # noqa: E402
from tests.tacsim.gelsight.helpers import sphere_indentation  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3, help="alternations of numpy and fast per case")
    ap.add_argument("--seconds", type=float, default=1.5, help="timed seconds per measurement")
    ap.add_argument("--no-torch", action="store_true", help="skip the torch twin")
    ap.add_argument("--only", choices=("calibrated", "analytic"), default=None,
                    help="time one optical model only (default: both, the default sensor's calibrated first)")
    args = ap.parse_args()
    default = resolve_sensor_config()
    modes = {"calibrated": default,
             "analytic": default.replace(optics=dataclasses.replace(default.optics, calibration=None))}
    assert default.optics.calibration is not None, "the default sensor is expected to be the calibrated one"
    for mode, cfg in modes.items():
        if args.only not in (None, mode):
            continue
        const = build_constants(cfg)
        cases = {
            "sphere_r5_d1": sphere_indentation(cfg, 5.0, 1.0),            # the typical contact
            "sphere_r4_d0.5": sphere_indentation(cfg, 4.0, 0.5),          # a fingertip-sized touch
            "sphere_r12_d2": sphere_indentation(cfg, 12.0, 2.0),          # a large contact
            "flat_full_frame": np.full((cfg.height_px, cfg.width_px), 0.5, np.float32),  # worst case
            "no_contact": np.zeros((cfg.height_px, cfg.width_px), np.float32),
        }
        # Compile the fast path's kernels before timing (numba caches them on disk after that).
        of.render_frame(cases["sphere_r5_d1"], const)
        for name, ind in cases.items():
            for rnd in range(args.rounds):
                for path, render in (("numpy", on.render_frame), ("fast", of.render_frame)):
                    k = iter(range(10 ** 9))
                    wall, cpu = timeit_cpu(lambda: render(ind, const, shear_mm=(0.2, 0.0), twist_rad=0.01,
                                                          noise_index=next(k)), min_seconds=args.seconds)
                    emit(f"optics_{path}/{mode}/{name}", wall, resolution="320x240", markers=True, round=rnd,
                         frames_per_cpu_s=round(1.0 / cpu, 1), cpu_share=round(cpu / wall, 2),
                         contact_fraction=round(float((ind > 0).mean()), 3))
    if args.no_torch:
        return
    const = build_constants(modes["calibrated"])
    ind5 = sphere_indentation(modes["calibrated"], 5.0, 1.0)
    tc = ot.TorchConstants.from_numpy(const, "cpu")
    for batch in (1, 16, 64):
        t = torch.as_tensor(np.repeat(ind5[None], batch, axis=0))
        s = timeit(lambda: ot.render_batch(t, tc), min_seconds=2.0, warmup=2, min_iters=3)
        emit(f"optics_torch_cpu/calibrated/sphere_r5_d1/batch{batch}", s, frames_per_call=batch, resolution="320x240")
    if torch.cuda.is_available():
        tg = ot.TorchConstants.from_numpy(const, "cuda")
        for batch in (64, 256):
            t = torch.as_tensor(np.repeat(ind5[None], batch, axis=0), device="cuda")

            def run():
                ot.render_batch(t, tg)
                torch.cuda.synchronize()
            s = timeit(run, min_seconds=2.0)
            emit(f"optics_torch_cuda/calibrated/sphere_r5_d1/batch{batch}", s, frames_per_call=batch,
                 resolution="320x240", device=torch.cuda.get_device_name(0))


if __name__ == "__main__":
    main()
