"""MP4 streams: what the encoder accepts and that a lossy stream encodes the same bytes every time."""

import hashlib

import numpy as np
import pytest

from randomization.dataset.video import LOSSLESS_PRESETS, MIN_LOSSY_SIDE_PX, VideoWriter, read_video


def _frames(n, h, w):
    yy, xx = np.mgrid[0:h, 0:w]
    return [np.stack([(xx * 7 + t * 11) % 255, (yy * 5 + t) % 255, (xx + yy) % 255], -1).astype(np.uint8)
            for t in range(n)]


def _encode(path, frames, lossless, compression="fast"):
    h, w = frames[0].shape[:2]
    vw = VideoWriter(path, 10, h, w, lossless=lossless, lossless_compression=compression)
    for f in frames:
        vw.add(f)
    vw.close()
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_tiny_lossy_frames_are_refused_with_the_fix(tmp_path):
    with pytest.raises(ValueError, match=rf"16x16 lossy video is not reproducible.*--camera-size {MIN_LOSSY_SIDE_PX}"):
        VideoWriter(tmp_path / "a.mp4", 10, 16, 16, lossless=False)
    # Lossless streams (touch) do not run the lookahead that misbehaves and stay allowed.
    frames = _frames(5, 16, 16)
    _encode(tmp_path / "b.mp4", frames, lossless=True)
    assert np.array_equal(read_video(tmp_path / "b.mp4"), np.stack(frames))


@pytest.mark.parametrize("side", [MIN_LOSSY_SIDE_PX, 96])
def test_lossy_encoding_gives_the_same_bytes_every_time(tmp_path, side):
    # On AVX-512 machines libx264's default code paths gave a different file in most of 12 encodes.
    rng = np.random.default_rng(0)
    frames = [np.clip(f.astype(np.int16) + rng.integers(0, 20, f.shape), 0, 255).astype(np.uint8)
              for f in _frames(30, side, side)]
    first = _encode(tmp_path / "a.mp4", frames, lossless=False)
    for i in range(8):
        junk = [rng.integers(0, 256, int(s), dtype=np.uint8) for s in rng.integers(10_000, 2_000_000, 10)]
        del junk  # a dirtied heap must not matter either
        assert _encode(tmp_path / f"r{i}.mp4", frames, lossless=False) == first


def test_both_lossless_compressions_are_exact_and_small_is_smaller(tmp_path):
    # Touch-like frames: smooth shading plus sensor noise, which is what makes the stream expensive.
    rng = np.random.default_rng(1)
    frames = [np.clip(f.astype(np.int16) + rng.integers(-6, 7, f.shape), 0, 255).astype(np.uint8)
              for f in _frames(12, 120, 160)]
    sizes = {}
    for c in LOSSLESS_PRESETS:
        path = tmp_path / f"{c}.mp4"
        _encode(path, frames, lossless=True, compression=c)
        assert np.array_equal(read_video(path), np.stack(frames)), c
        sizes[c] = path.stat().st_size
    assert sizes["small"] < sizes["fast"]
    with pytest.raises(ValueError, match="lossless compression must be one of fast, small, got 'tiny'"):
        VideoWriter(tmp_path / "x.mp4", 10, 32, 32, lossless=True, lossless_compression="tiny")
