"""The feature set of the dataset tests' tiny hand-made shards: state, action, flat markers, phase, two videos."""

from __future__ import annotations

from randomization.dataset import layout


def tiny_features(h: int, w: int, n_markers: int) -> list[layout.Feature]:
    return [
        layout.Feature("observation.state", "float32", (7,)),
        layout.Feature("action", "float32", (7,)),
        layout.Feature("observation.tactile.markers", "float32", (2 * n_markers,), layout.xy_names("marker", n_markers)),
        layout.Feature("phase", "int64", (1,)),
        layout.Feature("observation.images.wrist", "video", (h, w, 3)),
        layout.Feature("observation.tactile.image", "video", (h, w, 3)),
    ]
