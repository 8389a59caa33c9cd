"""CoACD convex decomposition (https://github.com/SarahWeiii/CoACD), version-pinned in the cache key."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from .spec import CoacdSettings
from .versions import package_versions


@functools.cache
def coacd_version() -> str:
    return package_versions(["coacd"])["coacd"] or "unknown"  # coacd is a dependency: "unknown" is a broken install


def run_coacd(mesh: Any, settings: CoacdSettings) -> list[Any]:
    """Decompose a closed trimesh (any unit) into convex parts.

    Returns:
        Convex ``trimesh.Trimesh`` parts (each re-hulled with qhull so that it is exactly convex).
    """
    import coacd

    from .geometry import convex_hull

    coacd.set_log_level("error")
    cm = coacd.Mesh(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64))
    parts = coacd.run_coacd(
        cm,
        threshold=settings.threshold,
        max_convex_hull=settings.max_convex_hull,
        preprocess_mode=settings.preprocess_mode,
        preprocess_resolution=settings.preprocess_resolution,
        resolution=settings.resolution,
        mcts_nodes=settings.mcts_nodes,
        mcts_iterations=settings.mcts_iterations,
        mcts_max_depth=settings.mcts_max_depth,
        max_ch_vertex=settings.max_ch_vertex,
        seed=settings.seed,
    )
    return [convex_hull(np.asarray(v, float)) for v, _ in parts]
