"""MP4 streams with PyAV: H.264 yuv420p for cameras, lossless RGB H.264 for touch."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import av
import numpy as np


class VideoWriter:
    """Append frames (H, W, 3 uint8) to one MP4. Single-threaded x264 so output is deterministic."""

    def __init__(self, path: Path, fps: float, height: int, width: int, lossless: bool):
        self.path = Path(path)
        self.container = av.open(str(self.path), "w", format="mp4")
        codec = "libx264rgb" if lossless else "libx264"
        self.stream = self.container.add_stream(codec, rate=Fraction(fps).limit_denominator(1000))
        self.stream.width, self.stream.height = width, height
        self.stream.pix_fmt = "rgb24" if lossless else "yuv420p"
        self.stream.options = {"crf": "0" if lossless else "20", "preset": "veryfast", "threads": "1",
                               "g": "15"}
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
