"""What made a shard besides its command: the package versions and the sensor model its manifest records
(a resume refuses shards made with other ones)."""

from __future__ import annotations

import platform

from assets.versions import package_versions

# The packages whose versions a shard manifest records (a resume refuses shards made with other ones).
SHARD_PACKAGES = ("tacsim", "pybullet", "sapien", "numpy", "pyarrow", "av", "torch", "taxim")


def shard_versions(sensor=None) -> dict:
    """What made a shard besides its command: package versions, and the sensor model (the content of
    the command's sensor YAML and its calibration's source, `sensor_model_id`): the YAML's path is in
    the command, but an edit to the file or another `taxim` changes the touch images without it.

    Args:
        sensor: the sensor config the shard's touch is rendered with; None: the shipped sensor.
    """
    from tacsim.gelsight.config import sensor_model_id

    return {"python": platform.python_version(), **package_versions(SHARD_PACKAGES),
            "sensor_model": sensor_model_id(sensor)}
