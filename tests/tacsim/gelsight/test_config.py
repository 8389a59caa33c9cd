import re

import pytest

from tacsim.gelsight.config import (
    DEFAULT_CONFIG_PATH, SensorConfig, SensorConfigError, load_sensor_config,
)


def test_default_yaml_matches_the_gelsight_mini_datasheet():
    cfg = load_sensor_config()
    assert (cfg.width_px, cfg.height_px) == (320, 240)
    assert cfg.mm_per_px == pytest.approx(0.0634)
    w, h = cfg.size_mm
    assert w == pytest.approx(20.3, abs=0.05) and h == pytest.approx(15.2, abs=0.05)
    assert (cfg.markers.rows, cfg.markers.cols) == (7, 9)
    assert cfg.markers.pitch_mm == pytest.approx(2.0)
    assert len(cfg.optics.leds) == 3


def test_yaml_round_trip(tmp_path):
    cfg = load_sensor_config().replace(mm_per_px=0.05, depth_render_scale=1.0)
    path = tmp_path / "s.yaml"
    cfg.save_yaml(path)
    assert load_sensor_config(path) == cfg


def test_config_is_frozen():
    cfg = SensorConfig()
    with pytest.raises(Exception):
        cfg.width_px = 10


@pytest.mark.parametrize("text, needle", [
    ("width_px: 0\n", "width_px must be a positive integer"),
    ("height_px: -5\n", "height_px must be a positive integer"),
    ("mm_per_px: .nan\n", "mm_per_px must be a positive finite number"),
    ("widht_px: 320\n", "unknown field(s) widht_px"),
    ("gel: {thickness_mm: -1}\n", "gel.thickness_mm must be a positive"),
    ("gel: {kernel_sigmas_mm: [0.2], kernel_weights: [0.5, 0.5]}\n", "equal length"),
    ("markers: {rows: 7.5}\n", "markers.rows must be a non-negative integer"),
    ("markers: {pitch_mm: 1.0, dot_radius_mm: 0.6}\n", "below half the pitch"),
    ("optics: {leds: [{color: [1, 0, 0], direction: [0, 0, 1]}]}\n", "exactly 3 LED groups"),
    ("width_px: [320\n", "not valid YAML"),
    ("- just a list\n", "must be a mapping"),
    ("optics: {background_rgb: [1, 2, red]}\n", "must hold numbers"),
])
def test_malformed_yaml_says_what_is_wrong(tmp_path, text, needle):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(SensorConfigError) as exc:
        load_sensor_config(path)
    assert needle in str(exc.value)
    assert str(path) in str(exc.value)


def test_missing_yaml_names_the_default(tmp_path):
    with pytest.raises(FileNotFoundError, match=str(DEFAULT_CONFIG_PATH.name)):
        load_sensor_config(tmp_path / "nope.yaml")


def test_sensor_model_id_changes_with_what_changes_the_touch_images(tmp_path):
    import dataclasses

    from tacsim.gelsight.config import sensor_model_id

    cfg = load_sensor_config()
    assert cfg.optics.calibration == "taxim:gelsight_mini", "the shipped default is the calibrated GelSight Mini"
    assert sensor_model_id() == sensor_model_id(cfg) == sensor_model_id(load_sensor_config())
    analytic = cfg.replace(optics=dataclasses.replace(cfg.optics, calibration=None))
    stiffer = cfg.replace(gel=dataclasses.replace(cfg.gel, foundation_modulus_mpa=5.0))
    # The gel's PyBullet compliance changes the physics the touch is made in (a corpus made with the
    # default feedback to the foundation model is another model's than one made with the constant penalty).
    assert cfg.gel.compliance == SensorConfig().gel.compliance == "foundation"
    penalty = cfg.replace(gel=dataclasses.replace(cfg.gel, compliance="penalty"))
    assert len({sensor_model_id(c) for c in (cfg, analytic, stiffer, penalty)}) == 4
    # A calibration file counts by its content: rewriting it in place is another sensor model.
    f = tmp_path / "mine.npz"
    f.write_bytes(b"one")
    mine = cfg.replace(optics=dataclasses.replace(cfg.optics, calibration=str(f)))
    before = sensor_model_id(mine)
    f.write_bytes(b"two")
    assert sensor_model_id(mine) != before


@pytest.mark.parametrize("field,value,needle", [
    ("compliance", "soft", "gel.compliance must be one of foundation, penalty"),
    ("compliance_range_n_per_m", [1000.0], "takes two numbers"),
    ("compliance_range_n_per_m", [5000.0, 1000.0], "(lowest, highest)"),
])
def test_a_bad_compliance_is_refused_with_the_field_named(field, value, needle):
    data = SensorConfig().to_dict()
    data["gel"][field] = value
    with pytest.raises(SensorConfigError, match=re.escape(needle)):
        SensorConfig.from_dict(data)
