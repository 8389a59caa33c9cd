"""`tacsim demo` (what `make demo` runs) presses on the sensor everything else uses (issue 33 item 5)."""

from tacsim.cli.demo import demo_configs
from tacsim.gelsight.config import load_sensor_config


def test_every_demo_press_uses_the_shipped_sensor():
    # It used PressConfig's dataclass default, the analytic optics: a grey gel no dataset or press has.
    shipped = load_sensor_config()
    assert all(cfg.sensor == shipped for _, cfg in demo_configs())
    sheet = dict(demo_configs())["sphere_shear"]  # the README's picture
    assert (sheet.depth_mm, sheet.shear_mm, sheet.radius_mm) == (1.0, (0.4, 0.0), 4.0)
