"""The env's view cameras: their names, their square size's one default, the range an env accepts, and the one check.

Every command that builds an episode env (`tacsim generate`, `eval`, `rollout`, `dataset rerender`, the
experiment corpora) and `tasks.env.EnvConfig` itself take their default from here, so a rollout, an
evaluation and a dataset show the same pixels unless told otherwise (issue 34: the default was written
six times, one of them 128), and so does every list of the views (it was written out eleven times). Kept free of
heavy imports: CLI parsers and configs read it.
"""

from __future__ import annotations

# The view cameras every env renders (tasks.env), in the order datasets and policies lay them out.
CAMERA_VIEWS = ("base", "side", "wrist")
# Square RGB side (pixels) of the base, side and wrist cameras when nobody says otherwise.
DEFAULT_CAMERA_SIZE = 96
# What an env renders at all (pixels per side). Lossy videos need more (tacsim.video.MIN_LOSSY_SIDE_PX).
MIN_CAMERA_SIZE = 8
MAX_CAMERA_SIZE = 2048


def check_camera_size(n, what: str, floor: int = MIN_CAMERA_SIZE) -> None:
    """Refuse a camera size that is not an integer in [floor, MAX_CAMERA_SIZE] pixels.

    Args:
        n: the size (pixels per side).
        what: how the caller's user spells it (``--camera-size``, ``EnvConfig.camera_height``).
        floor: the smallest size this caller accepts (default the env's own, MIN_CAMERA_SIZE).

    Raises:
        ValueError: the one-line message, naming `what`, the range and the value given.
    """
    if not isinstance(n, int) or isinstance(n, bool) or not floor <= n <= MAX_CAMERA_SIZE:
        raise ValueError(f"{what} must be an integer in [{floor}, {MAX_CAMERA_SIZE}] pixels, got {n!r}")
