"""The sensor keeps, per read, what its optics and markers were given (a TouchRecord), and the record
alone renders that read's frame again, bit for bit: in contact (depth rendered below the image size,
sheared, twisted), touching without visible penetration, and without contact."""

import importlib.util

import numpy as np
import pytest

from tacsim.gelsight.config import SensorConfig, load_sensor_config
from tacsim.gelsight.record import TouchRecord, indentation_at_output, render_record
from tacsim.gelsight.sensor import GelSightSensor
from tacsim.transforms import Pose
from tacsim.world import World

HAS_TAXIM = importlib.util.find_spec("taxim") is not None


def _same(a, b):
    assert np.array_equal(a.image, b.image)
    assert np.array_equal(a.markers_current, b.markers_current) and np.array_equal(a.markers_initial, b.markers_initial)
    assert np.array_equal(a.indentation_mm, b.indentation_mm) and np.array_equal(a.contact_mask, b.contact_mask)
    assert (a.normal_force_n, a.shear_mm, a.twist_rad, a.shear_force_n) == \
        (b.normal_force_n, b.shear_mm, b.twist_rad, b.shear_force_n)


@pytest.mark.parametrize("sensor_name", ["analytic", pytest.param(
    "shipped", marks=pytest.mark.skipif(not HAS_TAXIM, reason="the shipped sensor's calibration needs taxim"))])
def test_a_read_renders_again_from_its_record_alone(sensor_name):
    cfg = SensorConfig() if sensor_name == "analytic" else load_sensor_config()
    assert cfg.depth_render_scale < 1  # the record holds the render's own size; the resize is replayed
    with World() as w:
        t = cfg.gel.thickness_mm / 1000
        w_mm, h_mm = cfg.size_mm
        gel = w.add_primitive("gel", "box", (w_mm / 2000, h_mm / 2000, t / 2), pose=Pose([0, 0, -t / 2]))
        sensor = GelSightSensor(w, gel, -1, Pose([0, 0, -t / 2]), cfg, seed=4)
        z0 = 0.006
        ball = w.add_primitive("ball", "sphere", 0.004, mass=0.05, pose=Pose([0, 0, z0]))
        c = w.pb.createConstraint(ball.uid, -1, -1, -1, w.pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0], [0, 0, z0])
        path = [(0.0, 0.0, z0), (0.0, 0.0, 0.0041), (0.0, 0.0, 0.0034), (0.0004, 0.0, 0.0034),
                (0.0008, 0.0002, 0.0033), (0.0008, 0.0002, 0.0060)]
        seen = {"free": 0, "contact": 0}
        for x, y, z in path:
            rot = w.pb.getQuaternionFromEuler([0, 0, 0.05 if x > 0.0005 else 0.0])
            w.pb.changeConstraint(c, [x, y, z], rot, maxForce=200)
            for _ in range(8):
                w.step(substeps=1)
            frame = sensor.read()
            rec = sensor.last_record
            assert isinstance(rec, TouchRecord)
            _same(render_record(rec, sensor.const), frame)
            if rec.rendered:
                assert rec.indentation_mm.shape == (round(cfg.height_px * cfg.depth_render_scale),
                                                    round(cfg.width_px * cfg.depth_render_scale))
            seen["contact" if frame.in_contact else "free"] += 1
        assert seen["contact"] >= 3 and seen["free"] >= 1, seen


def test_a_record_without_penetration_is_the_untouched_gel():
    from tacsim.gelsight.constants import build_constants
    const = build_constants(SensorConfig())
    for rec in (TouchRecord(False, None, 3), TouchRecord(True, np.zeros((120, 160), np.float32), 3)):
        assert np.array_equal(render_record(rec, const).image, const.reference_images[3])
    small = np.zeros((120, 160), np.float32)
    assert indentation_at_output(small, 320, 240).shape == (240, 320)
    assert indentation_at_output(small, 160, 120) is small
