"""A dataset's touch record: per frame, what the GelSight's optics and markers were given after the
depth render (tacsim.gelsight.record.TouchRecord), one parquet file per shard beside its frames.

    record/chunk-CCC/file-FFF.parquet    one row per frame, in the row order of data/chunk-CCC/file-FFF.parquet

Columns (docs/factory.md, "The touch record"):

    frame_index      int64                 the frame's index in its episode (as the data file's)
    rendered         bool                  PyBullet reported contact on the gel: the depth camera ran
    noise_index      int32                 the sensor's noise frame
    shear_mm         2 x float64           gel x, y
    twist_rad        float64
    normal_force_n   float64               the elastic foundation's
    shear_force_n    2 x float64
    centre_px        2 x float64           the mechanics' contact centroid (x, y), NaN without contact
    render_size      2 x int32             (height, width) of the depth render; (0, 0) without one
    box              4 x int32             (y0, x0, height, width) of the indentation's support at render
                                           size; height 0 when nothing penetrates (or no render)
    indentation_bits list of int32         the box's float32 indentation (mm), row by row, as running
                                           differences of the values' IEEE-754 bit patterns (wrapping
                                           int32): a cumulative sum viewed as float32 gives them back
                                           exactly, so the optics get the same input again

The smooth indentation makes those differences small: with byte-stream split and zstd they take
about 40 % of the float32 values' bytes compressed the same way. A frame without contact costs a few
bytes, one in contact 3-10 kB at the default sizes (BENCHMARKS.md, "Touch record"). It is not a
LeRobot feature: LeRobot loads only what meta/info.json declares and never sees this folder; the
shard manifest lists the file (size, sha256) and declares `touch_record`, meta/info.json
`tacsim_touch_record`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from tacsim.gelsight.record import TouchRecord

RECORD_FORMAT = 1
_PAIR = pa.list_(pa.float64(), 2)
SCHEMA = pa.schema([
    ("frame_index", pa.int64()), ("rendered", pa.bool_()), ("noise_index", pa.int32()), ("shear_mm", _PAIR),
    ("twist_rad", pa.float64()), ("normal_force_n", pa.float64()), ("shear_force_n", _PAIR), ("centre_px", _PAIR),
    ("render_size", pa.list_(pa.int32(), 2)), ("box", pa.list_(pa.int32(), 4)),
    ("indentation_bits", pa.list_(pa.int32())),
], metadata={b"tacsim_touch_record": json.dumps({"format": RECORD_FORMAT}).encode()})


class TouchRecordError(ValueError):
    """A touch record file is missing, malformed or does not match its shard."""


def _support(ind: np.ndarray) -> tuple[int, int, int, int]:
    rows = np.flatnonzero(ind.max(axis=1) > 0)
    if len(rows) == 0:
        return 0, 0, 0, 0
    cols = np.flatnonzero(ind[rows[0]:rows[-1] + 1].max(axis=0) > 0)
    return int(rows[0]), int(cols[0]), int(rows[-1] - rows[0] + 1), int(cols[-1] - cols[0] + 1)


def encode_values(values: np.ndarray) -> np.ndarray:
    """float32 values (any shape) -> int32 running differences of their bit patterns, row-major."""
    bits = np.ascontiguousarray(values, np.float32).reshape(-1).view(np.int32)
    out = bits.copy()
    out[1:] -= bits[:-1]  # int32 arithmetic wraps: decode_values undoes it exactly
    return out


def decode_values(diffs: np.ndarray) -> np.ndarray:
    """encode_values' inverse: the float32 values, flat."""
    return np.cumsum(np.asarray(diffs, np.int32), dtype=np.int32).view(np.float32)


def encode(record: TouchRecord) -> dict:
    """One frame's row of the record file (without its frame_index): the indentation cropped to its
    support and encoded (encode_values). The factory keeps these, not the full maps, until a shard is
    written (a 160 x 120 map is 77 kB; a frame's row is what it touches)."""
    ind = record.indentation_mm
    size = tuple(ind.shape) if ind is not None else (0, 0)
    y0, x0, h, w = _support(ind) if ind is not None else (0, 0, 0, 0)
    return {"rendered": bool(record.rendered), "noise_index": int(record.noise_index),
            "shear_mm": [float(x) for x in record.shear_mm], "twist_rad": float(record.twist_rad),
            "normal_force_n": float(record.normal_force_n), "shear_force_n": [float(x) for x in record.shear_force_n],
            "centre_px": [float(x) for x in record.centre_px], "render_size": list(size), "box": [y0, x0, h, w],
            "indentation_bits": encode_values(ind[y0:y0 + h, x0:x0 + w]) if h else np.zeros(0, np.int32)}


def record_table(episodes: list[list]) -> pa.Table:
    """The record file's rows for episodes (in the shard's frame order) of per-frame TouchRecords or
    their `encode`d rows."""
    cols: dict[str, list] = {f.name: [] for f in SCHEMA}
    for frames in episodes:
        for i, r in enumerate(frames):
            row = encode(r) if isinstance(r, TouchRecord) else r
            cols["frame_index"].append(i)
            for k, v in row.items():
                cols[k].append(v)
    return pa.table(cols, schema=SCHEMA)


def write_record(table: pa.Table, path: Path) -> None:
    """Write a record table (the caller makes it atomic, as every file of a shard)."""
    pq.write_table(table, path, compression="zstd", use_byte_stream_split=["indentation_bits.list.element"],
                   use_dictionary=["frame_index", "noise_index", "render_size.list.element"])


def read_records(path: str | Path) -> list[TouchRecord]:
    """Every frame's TouchRecord of one record file, in its row order.

    Raises:
        TouchRecordError: not a touch record of a format this tacsim reads, or malformed rows.
    """
    path = Path(path)
    try:
        t = pq.read_table(path)
    except (OSError, pa.ArrowInvalid) as exc:
        raise TouchRecordError(f"{path}: unreadable touch record ({exc})") from None
    meta = (t.schema.metadata or {}).get(b"tacsim_touch_record")
    fmt = json.loads(meta).get("format") if meta else None
    if fmt != RECORD_FORMAT:
        raise TouchRecordError(f"{path}: touch record format {fmt!r}, this tacsim reads {RECORD_FORMAT}")
    # Python lists of the small columns only: the indentation's values stay one numpy array (its to_pydict
    # took a third of a retouch's reading).
    d = t.drop_columns(["indentation_bits"]).to_pydict()
    values = t.column("indentation_bits").combine_chunks()
    flat = values.values.to_numpy(zero_copy_only=False)
    offsets = values.offsets.to_numpy()
    out = []
    for i in range(t.num_rows):
        y0, x0, h, w = d["box"][i]
        size = tuple(d["render_size"][i])
        if not d["rendered"][i]:
            ind = None
        else:
            ind = np.zeros(size, np.float32)
            vals = flat[offsets[i]:offsets[i + 1]]
            if len(vals) != h * w or y0 + h > size[0] or x0 + w > size[1] or min(y0, x0, h, w) < 0:
                raise TouchRecordError(f"{path}: row {i} holds {len(vals)} indentation values for box "
                                       f"{(y0, x0, h, w)} in a {size} render")
            ind[y0:y0 + h, x0:x0 + w] = decode_values(vals).reshape(h, w)
        out.append(TouchRecord(rendered=bool(d["rendered"][i]), indentation_mm=ind, noise_index=int(d["noise_index"][i]),
                               shear_mm=tuple(d["shear_mm"][i]), twist_rad=d["twist_rad"][i],
                               normal_force_n=d["normal_force_n"][i], shear_force_n=tuple(d["shear_force_n"][i]),
                               centre_px=tuple(d["centre_px"][i])))
    return out


def frame_indices(path: str | Path) -> np.ndarray:
    """The record's frame_index column (validate compares it with the frames')."""
    return pq.read_table(path, columns=["frame_index"]).column("frame_index").to_numpy()
