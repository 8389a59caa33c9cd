"""A dataset's pose record: per frame, what the cameras were shown (tacsim.scene_record), one parquet
file per shard beside its frames, so the camera streams can be rendered again without the physics.

    record/poses/chunk-CCC/file-FFF.parquet    one row per frame, in the row order of data/chunk-CCC/file-FFF.parquet

Columns (docs/factory.md, "The pose record"):

    frame_index   int64                 the frame's index in its episode (as the data file's)
    state_bits    W x int32             the frame's scene state (tacsim.scene_record.SceneRecorder.capture:
                                        every drawing entity's and view camera's pose, x y z qw qx qy qz,
                                        then the entities' visibility, then the colours of the entities
                                        no body owns; float32) as IEEE-754 bit patterns, each minus the
                                        previous frame's of the episode (wrapping int32; frame 0 holds
                                        its own): a cumulative sum over an episode gives them back exactly

The file's schema metadata `tacsim_pose_record` holds the format and the `SceneLayout` (entity names,
cameras, coloured parts) that says which value is which. A still entity's differences are zeros, a moving
link's are small: with zstd a frame takes ~260-290 bytes at the default sizes (BENCHMARKS.md, "Pose
record"). It is not a LeRobot feature: LeRobot loads only what meta/info.json declares and never sees
this folder; the shard manifest lists the file (size, sha256) and declares `pose_record`, meta/info.json
`tacsim_pose_record`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from tacsim.scene_record import SceneLayout

RECORD_FORMAT = 1
_META_KEY = b"tacsim_pose_record"


class PoseRecordError(ValueError):
    """A pose record file is missing, malformed or does not match its shard."""


@dataclass(frozen=True, eq=False)
class PoseTrack:
    """One episode's scene states: float32 (frames, layout.width), SceneRecorder.capture's rows."""

    layout: SceneLayout
    states: np.ndarray

    def __post_init__(self) -> None:
        s = np.asarray(self.states, np.float32)
        if s.ndim != 2 or s.shape[1] != self.layout.width:
            raise PoseRecordError(f"scene states of shape {s.shape} for a layout of {self.layout.width} values a frame")
        object.__setattr__(self, "states", s)

    def __len__(self) -> int:
        return len(self.states)


def _deltas(states: np.ndarray) -> np.ndarray:
    bits = np.ascontiguousarray(states, np.float32).view(np.int32)
    out = bits.copy()
    out[1:] -= bits[:-1]  # int32 arithmetic wraps: _undelta undoes it exactly
    return out


def record_table(tracks: list[PoseTrack]) -> pa.Table:
    """The record file's rows for a shard's episodes, in its frame order (one layout for all).

    Raises:
        PoseRecordError: the episodes' layouts differ (they come from one env, so they cannot).
    """
    layouts = {json.dumps(t.layout.to_dict()) for t in tracks}
    if len(layouts) != 1:
        raise PoseRecordError("every episode of a shard needs the same scene layout (one env makes a shard)")
    width = tracks[0].layout.width
    bits = np.concatenate([_deltas(t.states) for t in tracks]) if tracks else np.zeros((0, width), np.int32)
    meta = {"format": RECORD_FORMAT, "layout": tracks[0].layout.to_dict()}
    return pa.table({"frame_index": pa.array(np.concatenate([np.arange(len(t)) for t in tracks]).astype(np.int64)),
                     "state_bits": pa.FixedSizeListArray.from_arrays(pa.array(bits.reshape(-1), pa.int32()), width)},
                    ).replace_schema_metadata({_META_KEY: json.dumps(meta).encode()})


def write_record(table: pa.Table, path: Path) -> None:
    """Write a record table (the caller makes it atomic, as every file of a shard). Plain zstd: the
    differences' high bytes are already zeros, a byte-stream split measured larger."""
    pq.write_table(table, path, compression="zstd", use_dictionary=["frame_index"])


def read_states(path: str | Path) -> tuple[SceneLayout, np.ndarray]:
    """(the layout, every frame's float32 scene state in the file's row order).

    Raises:
        PoseRecordError: not a pose record of a format this tacsim reads, or malformed rows.
    """
    path = Path(path)
    try:
        t = pq.read_table(path)
    except (OSError, pa.ArrowInvalid) as exc:
        raise PoseRecordError(f"{path}: unreadable pose record ({exc})") from None
    raw = (t.schema.metadata or {}).get(_META_KEY)
    meta = json.loads(raw) if raw else {}
    if meta.get("format") != RECORD_FORMAT:
        raise PoseRecordError(f"{path}: pose record format {meta.get('format')!r}, this tacsim reads {RECORD_FORMAT}")
    lay = SceneLayout.from_dict(meta["layout"])
    col = t.column("state_bits").combine_chunks()
    if t.num_rows and col.type.list_size != lay.width:
        raise PoseRecordError(f"{path}: {col.type.list_size} values a frame, its layout says {lay.width}")
    bits = col.values.to_numpy(zero_copy_only=False).astype(np.int32).reshape(t.num_rows, lay.width)
    fi = t.column("frame_index").to_numpy()
    starts = list(np.flatnonzero(fi == 0)) + [t.num_rows]
    if t.num_rows and starts[0] != 0:
        raise PoseRecordError(f"{path}: its first row is frame {fi[0]}, not an episode's frame 0")
    out = np.empty_like(bits)
    for a, b in zip(starts[:-1], starts[1:]):
        out[a:b] = np.cumsum(bits[a:b], axis=0, dtype=np.int32)
    return lay, out.view(np.float32)


def tracks(path: str | Path, bounds: list[tuple[int, int]]) -> list[PoseTrack]:
    """The file's episodes as PoseTracks, one per (first row, end row) of `bounds`."""
    lay, states = read_states(path)
    return [PoseTrack(lay, states[a:b]) for a, b in bounds]


def frame_indices(path: str | Path) -> np.ndarray:
    """The record's frame_index column (validate compares it with the frames')."""
    return pq.read_table(path, columns=["frame_index"]).column("frame_index").to_numpy()
