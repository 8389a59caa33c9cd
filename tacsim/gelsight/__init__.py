"""GelSight Mini sensor model: config as data, and the depth -> image optical pipeline."""

from tacsim.gelsight.config import (
    DEFAULT_CONFIG_PATH,
    SensorConfig,
    SensorConfigError,
    load_sensor_config,
    resolve_sensor_config,
)

__all__ = ["DEFAULT_CONFIG_PATH", "SensorConfig", "SensorConfigError", "load_sensor_config", "resolve_sensor_config"]
