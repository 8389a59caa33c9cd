"""Benchmark: what a policy trains on versus what it sees at evaluation (issue 30, train/eval skew).

    .venv/bin/python bench/bench_camera_codec.py [--task PegInHole] [--camera-size 80] [--seed 0]

Records one expert episode in this process with the factory's own env and loop (`make_env`,
`run_episode`, `--mode full`: base, side, wrist cameras and touch), keeps the raw frames the env
rendered, and encodes each stream with every candidate stream format on one core. Per stream and
format: decoded-versus-raw abs difference in DN (mean, 99th percentile, max; decoded with PyAV, as
tacsim's reader and LeRobot's `pyav` backend do), bytes and encode ms per frame, decode ms per frame.
`raw-step` is the mean abs change between consecutive raw frames: the signal a skew competes with.

Then the other fix, a codec round trip at evaluation: the ms per step to encode one frame alone and
decode it (through a file in a temporary folder), how far that single-frame (intra) round trip lands from the frame the policy trained on
(the same frame decoded from the recorded stream, which is mostly P/B frames), and how many frames the
recording encoder must be fed before it returns its first one (its lookahead: a policy cannot wait).
Prints one JSON line per result.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tacsim.video import X264_PARAMS, VideoWriter, read_video  # noqa: E402

# name -> (codec, pix_fmt, options). `lossy` is the camera format before issue 30; `rgb-*` are the
# lossless RGB H.264 the touch stream has always used (VideoWriter(lossless=True)).
FORMATS = {
    "lossy-yuv420p-crf20": ("libx264", "yuv420p", {"crf": "20", "preset": "veryfast"}),
    "yuv444p-qp0": ("libx264", "yuv444p", {"qp": "0", "preset": "ultrafast"}),
    "rgb-crf0-ultrafast": ("libx264rgb", "rgb24", {"crf": "0", "preset": "ultrafast"}),
    "rgb-crf0-veryfast": ("libx264rgb", "rgb24", {"crf": "0", "preset": "veryfast"}),
}


def encode(path: Path, frames: np.ndarray, codec: str, pix_fmt: str, options: dict, fps: float = 10) -> float:
    """Encode frames as VideoWriter does (one thread, baseline SIMD, GOP 15); seconds spent."""
    t0 = time.perf_counter()
    with av.open(str(path), "w", format="mp4") as c:
        s = c.add_stream(codec, rate=Fraction(fps).limit_denominator(1000))
        s.width, s.height, s.pix_fmt = frames.shape[2], frames.shape[1], pix_fmt
        s.options = {**options, "threads": "1", "g": "15", **X264_PARAMS}
        s.thread_count = 1
        for img in frames:
            for p in s.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")):
                c.mux(p)
        for p in s.encode():
            c.mux(p)
    return time.perf_counter() - t0


def diff(a: np.ndarray, b: np.ndarray) -> dict:
    d = np.abs(a.astype(np.int16) - b.astype(np.int16))
    return {"mean_dn": round(float(d.mean()), 3), "p99_dn": float(np.percentile(d, 99)), "max_dn": int(d.max())}


def record(task: str, camera_size: int, seed: int) -> tuple[dict[str, np.ndarray], float]:
    from randomization.cli import resolve_tasks
    from randomization.factory import GenerateConfig, make_env, plan_shards, run_episode
    # The task id as `tacsim generate --task` resolves it: the draw is seeded by it.
    cfg = GenerateConfig(tasks=resolve_tasks(task), episodes=1, out="unused", seed=seed, mode="full", camera_size=camera_size,
                         keep_failures=True)
    env = make_env(cfg, cfg.tasks[0])
    try:
        rec, _ = run_episode(env, cfg, plan_shards(cfg)[0], 0)
        fps = env.config.control_hz
    finally:
        env.close()
    return {k: v for k, v in rec.frames.items() if v.ndim == 4}, fps


def eval_round_trip(frames: np.ndarray, decoded_stream: np.ndarray, tmp: Path) -> dict:
    """Encode each frame alone (lossy camera settings) and decode it: cost per step, and the distance
    to what training decoded from the recorded stream."""
    codec, pix_fmt, opts = FORMATS["lossy-yuv420p-crf20"]
    out, t0 = [], time.perf_counter()
    for img in frames:
        encode(tmp / "one.mp4", img[None], codec, pix_fmt, opts)
        out.append(read_video(tmp / "one.mp4")[0])
    ms = 1000 * (time.perf_counter() - t0) / len(frames)
    # Lookahead: frames the recording encoder takes before it gives back its first packet.
    with av.open(str(tmp / "lag.mp4"), "w", format="mp4") as c:
        s = c.add_stream(codec, rate=10)
        s.width, s.height, s.pix_fmt = frames.shape[2], frames.shape[1], pix_fmt
        s.options = {**opts, "threads": "1", "g": "15", **X264_PARAMS}
        lag = 0
        for img in frames:
            lag += 1
            if s.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")):
                break
    single = np.stack(out)
    return {"ms_per_step": round(ms, 2), "single_vs_stream": diff(single, decoded_stream),
            "single_vs_raw": diff(single, frames), "encoder_frames_before_first_packet": lag}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="PegInHole")
    ap.add_argument("--camera-size", type=int, default=80)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    t0 = time.perf_counter()
    streams, fps = record(args.task, args.camera_size, args.seed)
    machine = f"{platform.machine()} {os.cpu_count()} cpu"
    n = len(next(iter(streams.values())))
    print(json.dumps({"name": "camera_codec/episode", "task": args.task, "frames": n, "camera_size": args.camera_size,
                      "record_s": round(time.perf_counter() - t0, 1), "machine": machine}), flush=True)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for key, frames in streams.items():
            step = np.abs(np.diff(frames.astype(np.int16), axis=0))
            base = {"stream": key, "shape": list(frames.shape[1:]), "raw_step_mean_dn": round(float(step.mean()), 3)}
            decoded_lossy = None
            for name, (codec, pix_fmt, opts) in FORMATS.items():
                path = tmp / f"{name}.mp4"
                sec = encode(path, frames, codec, pix_fmt, opts, fps)
                t1 = time.perf_counter()
                dec = read_video(path)
                dsec = time.perf_counter() - t1
                if name == "lossy-yuv420p-crf20":
                    decoded_lossy = dec
                print(json.dumps({"name": f"camera_codec/{name}", **base, **diff(dec, frames),
                                  "kb_per_frame": round(path.stat().st_size / n / 1024, 2),
                                  "encode_ms_per_frame": round(1000 * sec / n, 3),
                                  "decode_ms_per_frame": round(1000 * dsec / n, 3), "machine": machine}), flush=True)
            # The writer itself, as the dataset uses it (so the table's lossless row is what ships).
            vw = VideoWriter(tmp / "writer.mp4", fps, frames.shape[1], frames.shape[2], lossless=True)
            for img in frames:
                vw.add(img)
            vw.close()
            assert np.array_equal(read_video(tmp / "writer.mp4"), frames), f"{key}: VideoWriter(lossless) not exact"
            if key.startswith("observation.images."):
                print(json.dumps({"name": "camera_codec/eval-round-trip", **base,
                                  **eval_round_trip(frames, decoded_lossy, tmp), "machine": machine}), flush=True)


if __name__ == "__main__":
    main()
