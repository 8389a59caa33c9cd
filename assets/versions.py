"""Installed package versions, as every output records them (asset cache keys, shard manifests,
checkpoints, ``tacsim doctor``).

It lives in ``assets``, the bottom layer, because the asset cache key needs CoACD's version and
``assets`` may not import ``tacsim`` (``tacsim`` imports ``assets``, and importing ``tacsim`` loads
PyBullet); every layer above imports it from here. Standard library only.
"""

from __future__ import annotations

from importlib.metadata import version
from typing import Iterable, Mapping


def package_versions(packages: Iterable[str] | Mapping[str, str]) -> dict[str, str | None]:
    """The installed version of each package, None where it is not installed.

    Args:
        packages: distribution names (each is also its key in the result), or a mapping from the key to
            write to the distribution name (``{"vector_quantize_pytorch": "vector-quantize-pytorch"}``).

    Returns:
        {key: version string or None}, in the order given.
    """
    names = dict(packages) if isinstance(packages, Mapping) else {p: p for p in packages}
    out: dict[str, str | None] = {}
    for key, dist in names.items():
        try:
            out[key] = version(dist)
        except Exception:  # not installed, or its metadata unreadable: recorded as unknown, never fatal
            out[key] = None
    return out
