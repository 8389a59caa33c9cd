"""The writer's image statistics (LeRobot's per-channel stats over every pixel) are exact."""

import numpy as np

from randomization.dataset.writer import video_stats


def _reference(videos):
    px = np.concatenate([v.reshape(-1, 3).astype(np.int64) for v in videos if len(v)])
    return {"count": sum(len(v) for v in videos), "pixels": len(px), "sum": (px.sum(0) / 255).tolist(),
            "sumsq": ((px * px).sum(0) / 255 ** 2).tolist(), "min": (px.min(0) / 255).tolist(),
            "max": (px.max(0) / 255).tolist()}


def test_video_stats_equal_summing_every_pixel():
    rng = np.random.default_rng(3)
    # 37 frames: blocks of 16 and a remainder; an odd size; a channel that never leaves one value; an empty stream.
    a = rng.integers(0, 256, (37, 24, 33, 3), dtype=np.uint8)
    a[..., 2] = 7
    b = rng.integers(100, 120, (5, 8, 8, 3), dtype=np.uint8)
    b[..., 2] = 7
    empty = np.zeros((0, 8, 8, 3), np.uint8)
    got, want = video_stats([a, empty, b]), _reference([a, empty, b])
    assert got["count"] == want["count"] == 42 and got["pixels"] == want["pixels"]
    for k in ("sum", "sumsq", "min", "max"):
        np.testing.assert_allclose(got[k], want[k], rtol=1e-12)
    assert got["min"][2] == got["max"][2] == 7 / 255


def test_video_stats_blocks_stay_exact_past_float32_counts():
    """calcHist counts in float32 (exact below 2**24): a block of large frames must not pass that many pixels
    of one value."""
    v = np.full((3, 2401, 2401, 3), 200, np.uint8)  # 17 294 403 pixels of one value: odd, past 2**24
    s = video_stats([v])
    assert s["pixels"] == 3 * 2401 * 2401
    assert s["sum"][0] == 3 * 2401 * 2401 * 200 / 255
