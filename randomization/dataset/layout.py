"""The LeRobot v3 layout as tacsim writes it, and the feature declarations (shape_meta).

    meta/info.json                               codebase_version "v3.0", fps, features, totals, templates
    meta/stats.json                              per feature, in its shape: min/max/mean/std/count (videos:
                                                 per channel, 3 x 1 x 1, in [0, 1])
    meta/tasks.parquet                           the instruction texts as the pandas index `task`, with
                                                 their `task_index` (what LeRobot reads)
    meta/episodes/chunk-CCC/file-FFF.parquet     one row per episode of shard FFF
    meta/manifests/shard-SSSSSS.json             tacsim: files (size, sha256), seeds, versions, config
    data/chunk-CCC/file-FFF.parquet              one row per frame
    videos/<key>/chunk-CCC/file-FFF.mp4          the shard's episodes back to back
    record/chunk-CCC/file-FFF.parquet            tacsim: the touch record, one row per frame (what the
                                                 optics were given; touch_record.py), not a LeRobot feature
    record/poses/chunk-CCC/file-FFF.parquet      tacsim: the pose record, one row per frame (what the
                                                 cameras were shown; pose_record.py), not a LeRobot feature

A shard is the unit of work and of crash safety; shard s is file s % 1000 of chunk s // 1000.
Every video is lossless RGB H.264 (libx264rgb, crf 0, the preset by ``GenerateConfig.tactile_compression``):
the touch because LeRobot's default AV1 at crf 30 smears the sub-pixel marker motion that carries shear;
the cameras (since issue 30) so that a policy trains on the pixels the env renders at evaluation: the
H.264 yuv420p crf 20 they had decoded 1.2-1.8 DN (mean) and up to ~70 DN away from the render at
80-96 px, against ~0.2 DN between consecutive frames (docs/factory.md). A shard made before declares
its lossy camera streams (``video.lossless`` false); ``lossy_video_keys`` reads that.

What LeRobot (v3.0, ``LeRobotDataset``) needs beyond the layout, and tacsim's dataset format 2 writes:
every video feature names its axes ("height", "width", "channels"); numeric features are 1-D (a 2-D
shape means nested lists in LeRobot's parquet, so tacsim declares e.g. the markers flat, x and y
interleaved); ``fps`` is an integer. Format 1 (before 2026-12) lacked these; ``tacsim dataset upgrade``
rewrites its metadata.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

CODEBASE_VERSION = "v3.0"
ROBOT_TYPE = "franka_panda_gelsight_sim"
CHUNK_SIZE = 1000
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
MANIFEST_PATH = "meta/manifests/shard-{shard:06d}.json"
# tacsim's touch record (issue 32; randomization.dataset.touch_record): not a LeRobot feature.
RECORD_PATH = "record/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
# tacsim's pose record (issue 32; randomization.dataset.pose_record): not a LeRobot feature.
POSE_RECORD_PATH = "record/poses/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
TACTILE_VIDEO_KEY = "observation.tactile.image"  # lossless in every tacsim dataset, old or new
# tacsim's own dataset format marker (meta/info.json "tacsim_format"; absent means 1). 2: LeRobot-loadable
# metadata (video axis names, flat 2-D features, per-channel video stats, tasks.parquet's index, int fps).
TACSIM_FORMAT = 2
VIDEO_NAMES = ("height", "width", "channels")
DATA_FILES_SIZE_IN_MB = 100   # LeRobot's info.json fields; tacsim's files are one per shard, whatever their size
VIDEO_FILES_SIZE_IN_MB = 200


def shard_location(shard: int) -> tuple[int, int]:
    return shard // CHUNK_SIZE, shard % CHUNK_SIZE


def data_path(shard: int) -> str:
    c, f = shard_location(shard)
    return DATA_PATH.format(chunk_index=c, file_index=f)


def video_path(key: str, shard: int) -> str:
    c, f = shard_location(shard)
    return VIDEO_PATH.format(video_key=key, chunk_index=c, file_index=f)


def episodes_path(shard: int) -> str:
    c, f = shard_location(shard)
    return EPISODES_PATH.format(chunk_index=c, file_index=f)


def record_path(shard: int) -> str:
    c, f = shard_location(shard)
    return RECORD_PATH.format(chunk_index=c, file_index=f)


def pose_record_path(shard: int) -> str:
    c, f = shard_location(shard)
    return POSE_RECORD_PATH.format(chunk_index=c, file_index=f)


def manifest_path(shard: int) -> str:
    return MANIFEST_PATH.format(shard=shard)


def info_fps(fps: float) -> int | float:
    """fps as info.json declares it: an int (LeRobot's type) when the rate is a whole number."""
    return int(fps) if float(fps).is_integer() else float(fps)


def xy_names(prefix: str, n: int) -> tuple[str, ...]:
    """Names of n points flattened x, y interleaved: prefix_0.x, prefix_0.y, prefix_1.x, ..."""
    return tuple(f"{prefix}_{i}.{c}" for i in range(n) for c in "xy")


@dataclass(frozen=True)
class Feature:
    """One stream: dtype 'video' (H, W, 3 uint8 frames) or a numeric dtype with a 1-D shape.

    A numeric stream with more than one axis (the markers' (N, 2)) is declared flat, its axes in
    `names` (``xy_names``): LeRobot maps a 2-D shape to nested lists, which its loader cannot cast
    from the flat rows tacsim stores. Its frames may keep their axes; they are flattened on write.
    Raises ValueError for a 2-D numeric shape or for names that do not match the shape."""

    key: str
    dtype: str
    shape: tuple[int, ...]
    names: tuple[str, ...] | None = None

    def __post_init__(self):
        if self.is_video:
            if len(self.shape) != 3 or self.shape[2] != 3:
                raise ValueError(f"video feature {self.key!r} has shape {self.shape}; videos are (height, width, 3)")
        elif len(self.shape) != 1:
            raise ValueError(f"feature {self.key!r} has shape {self.shape}: declare numeric features flat, e.g. "
                             f"({int(math.prod(self.shape))},) with names such as layout.xy_names(...) "
                             "(LeRobot stores a 2-D shape as nested lists)")
        if self.names is not None and not self.is_video and len(self.names) != self.shape[0]:
            raise ValueError(f"feature {self.key!r}: {len(self.names)} names for shape {self.shape}")

    @property
    def is_video(self) -> bool:
        return self.dtype == "video"

    def to_info(self, fps: float | None = None, lossless: bool = True) -> dict:
        """The feature as meta/info.json declares it (LeRobot v3.0's keys). `lossless`: how its video is
        stored (``writer.write_shard``'s ``lossless_cameras``; the touch stream always is)."""
        if self.is_video:
            info = {"video.codec": "h264", "video.pix_fmt": "rgb24" if lossless else "yuv420p",
                    "video.lossless": lossless, "video.height": self.shape[0], "video.width": self.shape[1],
                    "video.channels": 3, "video.is_depth_map": False, "has_audio": False}
            if fps is not None:
                info["video.fps"] = info_fps(fps)
            return {"dtype": "video", "shape": list(self.shape), "names": list(VIDEO_NAMES), "info": info}
        return {"dtype": self.dtype, "shape": list(self.shape), "names": list(self.names) if self.names else None}


def lossy_video_keys(features: dict) -> list[str]:
    """The video features a shard's (or info.json's) declarations say are stored lossy: camera streams
    written before issue 30 (H.264 yuv420p crf 20); today's factory stores none."""
    return [k for k, f in features.items() if f["dtype"] == "video" and f.get("info", {}).get("video.lossless") is False]


def upgrade_feature(key: str, feat: dict, fps: float) -> dict:
    """A format-1 feature declaration in format 2: video axis names and fps; a 2-D numeric shape
    declared flat (its rows are stored flat already, so no frame changes)."""
    feat = dict(feat)
    if feat["dtype"] == "video":
        feat["names"] = list(VIDEO_NAMES)
        feat["info"] = {**feat.get("info", {}), "video.is_depth_map": False, "has_audio": False,
                        "video.fps": info_fps(fps)}
    elif len(feat["shape"]) > 1:
        shape = feat["shape"]
        feat["shape"] = [math.prod(shape)]
        if len(shape) == 2 and shape[1] == 2:  # points: observation.tactile.markers -> marker_0.x, marker_0.y, ...
            last = key.rsplit(".", 1)[-1]
            feat["names"] = list(xy_names(last[:-1] if last.endswith("s") else last, shape[0]))
        else:
            feat["names"] = [f"{key}.{i}" for i in range(math.prod(shape))]
    return feat


# Columns every frame row has, besides the features.
INDEX_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
