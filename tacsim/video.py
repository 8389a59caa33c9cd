"""MP4 streams with PyAV, pinned so the same frames give the same bytes in any process: lossless RGB
H.264 for every stream of a dataset (touch and, since issue 30, cameras: what a policy trains on is what
the env renders), H.264 yuv420p for videos people watch (rollouts, evaluations, `dataset view`). The
one writer of datasets, rollouts and evaluation videos."""

from __future__ import annotations

import platform
from fractions import Fraction
from pathlib import Path

import av
import numpy as np


# libx264 (as bundled with PyAV) reads uninitialised memory in its lookahead when a lossy frame is
# this small (valgrind: 16x16 reads it, 24, 28, 32, 64 and 128 do not; lossless mode never), so the
# same frames encode differently in processes whose heaps differ: up to 24 DN after decoding. Below
# this side the output is not reproducible, so lossy streams refuse it.
MIN_LOSSY_SIDE_PX = 32

# libx264's AVX-512 code paths give run-to-run different bytes for the same frames on AVX-512 CPUs
# (measured on a Xeon VM: 10 variants in 12 encodes of one 224x224 clip, decoded frames up to 24 DN
# apart), so --workers 2 did not reproduce --workers 1. With the x86-64 baseline (SSE2) every encode
# is byte-identical, on every x86-64 machine, for ~10 % more encode time (4.1 vs 3.7 ms a 224 px frame).
X264_PARAMS = {"x264-params": "asm=MMX2,SSE,SSE2"} if platform.machine().lower() in ("x86_64", "amd64") else {}

# The lossless streams' x264 preset, by what the user trades; it matters for the touch (the cameras' 96 px
# renders take ~1 KB and ~0.15 ms a frame either way). The GelSight sensor noise does not
# compress, so entropy coding is most of the cost: "small" (veryfast, CABAC) takes ~10 ms a 240 x 320
# frame on one x86 core, "fast" (ultrafast, CAVLC) ~2.5 ms for ~15 % more bytes (99 vs 114 KB a frame).
# Both are bit-exact lossless; readers need not know which one wrote a file.
LOSSLESS_PRESETS = {"fast": "ultrafast", "small": "veryfast"}


class VideoWriter:
    """Append frames (H, W, 3 uint8) to one MP4. Single-threaded x264 on baseline SIMD, so the same
    frames give the same bytes in any process. `mark`: tag the file as tacsim's (`assets.outputs`), for a
    video written under a name the user chose, which a re-run may then replace."""

    def __init__(self, path: Path, fps: float, height: int, width: int, lossless: bool,
                 lossless_compression: str = "fast", mark: bool = False):
        if lossless_compression not in LOSSLESS_PRESETS:
            raise ValueError(f"lossless compression must be one of {', '.join(LOSSLESS_PRESETS)}, "
                             f"got {lossless_compression!r}")
        if not lossless and min(height, width) < MIN_LOSSY_SIDE_PX:
            raise ValueError(f"{Path(path).name}: a {width}x{height} lossy video is not reproducible (libx264 "
                             f"reads uninitialised memory below {MIN_LOSSY_SIDE_PX} px); use frames of at least "
                             f"{MIN_LOSSY_SIDE_PX}x{MIN_LOSSY_SIDE_PX} (rollout --video: --camera-size {MIN_LOSSY_SIDE_PX} "
                             "or more), or a lossless video")
        self.path = Path(path)
        self.container = av.open(str(self.path), "w", format="mp4")
        if mark:
            from assets.outputs import MARK
            self.container.metadata["comment"] = MARK
        codec = "libx264rgb" if lossless else "libx264"
        self.stream = self.container.add_stream(codec, rate=Fraction(fps).limit_denominator(1000))
        self.stream.width, self.stream.height = width, height
        self.stream.pix_fmt = "rgb24" if lossless else "yuv420p"
        preset = LOSSLESS_PRESETS[lossless_compression] if lossless else "veryfast"
        self.stream.options = {"crf": "0" if lossless else "20", "preset": preset, "threads": "1",
                               "g": "15", **X264_PARAMS}
        self.stream.thread_count = 1
        self.frames = 0

    def add(self, img: np.ndarray) -> None:
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(img, np.uint8), format="rgb24")
        for pkt in self.stream.encode(frame):
            self.container.mux(pkt)
        self.frames += 1

    def close(self) -> None:
        for pkt in self.stream.encode():
            self.container.mux(pkt)
        self.container.close()


def read_video(path: Path) -> np.ndarray:
    """All frames of an MP4 as (T, H, W, 3) uint8."""
    with av.open(str(path)) as c:
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    if not frames:
        return np.zeros((0, 0, 0, 3), np.uint8)
    return np.stack(frames)


def count_frames(path: Path) -> int:
    """Frames in an MP4 by demuxing packets (no decoding); raises on a broken file."""
    with av.open(str(path)) as c:
        return sum(1 for p in c.demux(video=0) if p.size > 0)
