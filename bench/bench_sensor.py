"""Benchmarks (b) and (c): a full sensor frame in a scene, 320x240 output, one core.

(b) in contact: PyBullet step + SAPIEN depth capture + optical model + markers;
(c) no contact: PyBullet step + contact query, render skipped, reference frame returned.

    .venv/bin/python bench/bench_sensor.py [--optics calibrated|analytic] [--seconds 1.5]

The sensor is the default one (`resolve_sensor_config()`: the shipped YAML, calibrated optics);
`--optics analytic` times its analytic variant (the same config without `optics.calibration`, what
BENCHMARKS.md's issue-2 table (b)/(c) measured). Each row names its optics.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bench._common import emit, pin_one_core, timeit  # noqa: E402

pin_one_core()

from tacsim.gelsight.config import SensorConfig, resolve_sensor_config  # noqa: E402
from tacsim.gelsight.sensor import GelSightSensor  # noqa: E402
from tacsim.render_device import probe_render_device  # noqa: E402
from tacsim.transforms import Pose  # noqa: E402
from tacsim.world import World, WorldConfig  # noqa: E402


def scene(cfg: SensorConfig, touching: bool):
    w = World(WorldConfig(physics_hz=480.0, control_hz=20.0))
    t = cfg.gel.thickness_mm / 1000
    w_mm, h_mm = cfg.size_mm
    gel = w.add_primitive("gel", "box", (w_mm / 2000, h_mm / 2000, t / 2), pose=Pose([0, 0, -t / 2]))
    sensor = GelSightSensor(w, gel, -1, Pose([0, 0, -t / 2]), cfg)
    z = 0.004 - 0.0008 if touching else 0.006
    ball = w.add_primitive("ball", "sphere", 0.004, mass=0.05, pose=Pose([0, 0, z]))
    w.pb.createConstraint(ball.uid, -1, -1, -1, w.pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0], [0, 0, z])
    return w, sensor


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--optics", choices=("calibrated", "analytic"), default="calibrated",
                    help="the default sensor's calibrated optics or its analytic variant (default: calibrated)")
    ap.add_argument("--seconds", type=float, default=1.5, help="timed seconds per measurement (default: 1.5)")
    args = ap.parse_args()
    base = resolve_sensor_config()
    if args.optics == "analytic":
        base = base.replace(optics=dataclasses.replace(base.optics, calibration=None))
    dev = probe_render_device()
    for scale in (0.5, 1.0):
        cfg = base.replace(depth_render_scale=scale)
        w, sensor = scene(cfg, touching=True)

        def frame():
            w.step(substeps=1)  # one physics step, then the sensor frame
            return sensor.read()
        f = frame()
        assert f.in_contact, "benchmark scene lost contact"
        s = timeit(frame, warmup=10, min_seconds=args.seconds)
        emit(f"sensor_frame_contact/{args.optics}/depth_{int(cfg.width_px * scale)}x{int(cfg.height_px * scale)}", s,
             resolution="320x240", render_device=dev.name, normal_force_n=round(f.normal_force_n, 2))
        # Where the time goes: the depth capture alone.
        s_depth = timeit(sensor.capture_indentation, warmup=5, min_seconds=args.seconds)
        emit(f"depth_capture_only/depth_{int(cfg.width_px * scale)}x{int(cfg.height_px * scale)}", s_depth,
             render_device=dev.name)
        w.close()
    w, sensor = scene(base, touching=False)

    def free():
        w.step(substeps=1)
        return sensor.read()
    assert not free().in_contact
    emit(f"sensor_frame_no_contact/{args.optics}", timeit(free, min_seconds=args.seconds), resolution="320x240",
         renders=sensor.renders)
    w.close()


if __name__ == "__main__":
    main()
