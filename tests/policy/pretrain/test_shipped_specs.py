"""The randomization specs shipped in policy/pretrain/ (the sim-to-real stand-ins, the fixed-marker pre-training
corpus) load, and do what their comments say: the one-sensor ones keep one marker layout for every episode
while the gel and the LEDs still vary."""

from pathlib import Path

import numpy as np
import pytest

from randomization.sampling import draw_episode
from randomization.sensor_dr import randomized_sensor_config
from randomization.specs import RandomizationSpec
from tacsim.gelsight.config import SensorConfig
from tacsim.gelsight.constants import marker_grid, marker_visibility

SPECS = sorted((Path(__file__).resolve().parents[3] / "policy" / "pretrain").glob("*.yaml"))
ONE_LAYOUT = {"sim2real_standin_one_sensor.yaml", "fixed_markers.yaml"}


def _sensor(spec, episode):
    tactile = draw_episode(spec, 100, "tacsim/PegInHole-v0", episode).values["tactile"]
    return tactile, randomized_sensor_config(SensorConfig(), tactile)


def test_the_shipped_specs_are_all_here():
    assert {p.name for p in SPECS} >= ONE_LAYOUT | {"sim2real_standin.yaml"}


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.name)
def test_spec_loads_and_keeps_or_redraws_the_marker_layout(path):
    spec = RandomizationSpec.load_yaml(path)
    assert spec.dr == ("tactile",)
    (ta, a), (tb, b) = _sensor(spec, 0), _sensor(spec, 1)
    assert ta["gel_stiffness_scale"] != tb["gel_stiffness_scale"] and ta["led_color_scale"] != tb["led_color_scale"]
    same = np.array_equal(marker_grid(a), marker_grid(b)) and np.array_equal(marker_visibility(a), marker_visibility(b))
    assert same == (path.name in ONE_LAYOUT)
