"""The LeRobot v3.0 contract a tacsim dataset keeps, checked from the files (LeRobot is not imported).

What ``LeRobotDataset(repo_id, root=DIR)`` and ``lerobot-train`` read, from LeRobot's documented format
(``meta/info.json`` features, ``meta/tasks.parquet``, ``meta/stats.json``):

* ``fps`` is an int;
* a video feature has shape (height, width, channels) and ``names`` ["height", "width", "channels"]
  (the policy code reads ``names[2]`` to find the channel axis);
* a numeric feature's rows are stored in its declared shape: a scalar column for (1,), a list of D
  values for (D,); LeRobot casts a 2-D shape to nested lists, so tacsim declares such streams flat;
* ``meta/tasks.parquet`` holds the task texts as the pandas index, named ``task``, with a
  ``task_index`` column; row i is task i (LeRobot reads ``tasks.iloc[i].name``);
* ``meta/stats.json`` has min, max, mean, std and count for every feature, in the feature's shape;
  for a video per channel, (3, 1, 1), in [0, 1].

``tacsim dataset validate`` reports every broken point; the unit tests check the writer against it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from randomization.dataset import layout

STAT_KEYS = ("min", "max", "mean", "std", "count")


def _stat_shape(feat: dict) -> tuple[int, ...]:
    return (3, 1, 1) if feat["dtype"] == "video" else tuple(feat["shape"])


def column_problem(name: str, typ: pa.DataType, feat: dict) -> str | None:
    """What is wrong with a frame column's Arrow type for its declared feature, or None."""
    shape = tuple(feat["shape"])
    if shape == (1,):
        if pa.types.is_list(typ) or pa.types.is_fixed_size_list(typ) or pa.types.is_large_list(typ):
            return f"column {name!r} holds lists but is declared a scalar (shape [1])"
        return None
    if len(shape) != 1:
        return f"{name!r} is declared with shape {list(shape)}: LeRobot reads a 2-D feature as nested lists"
    if not (pa.types.is_list(typ) or pa.types.is_fixed_size_list(typ)):
        return f"column {name!r} is {typ}, declared a list of {shape[0]}"
    if pa.types.is_nested(typ.value_type):
        return f"column {name!r} holds nested lists ({typ}), declared flat {list(shape)}"
    if pa.types.is_fixed_size_list(typ) and typ.list_size != shape[0]:
        return f"column {name!r} holds lists of {typ.list_size}, declared {shape[0]}"
    return None


def tasks_problems(root: Path, info: dict) -> list[str]:
    rel = "meta/tasks.parquet"
    try:
        t = pq.read_table(root / rel)
    except Exception as exc:
        return [f"{rel}: unreadable ({exc})"]
    problems = []
    meta = json.loads((t.schema.metadata or {}).get(b"pandas", b"{}"))
    if meta.get("index_columns") != ["task"] or "task" not in t.column_names:
        problems.append(f"{rel}: the task texts are not the pandas index named 'task' (LeRobot reads each frame's "
                        "task as 0, 1, ...)")
    if "task_index" not in t.column_names:
        problems.append(f"{rel}: no task_index column")
    elif t.column("task_index").to_pylist() != list(range(t.num_rows)):
        problems.append(f"{rel}: task_index is not 0..{t.num_rows - 1} in row order (LeRobot finds task i at row i)")
    if info.get("total_tasks") != t.num_rows:
        problems.append(f"meta/info.json: total_tasks {info.get('total_tasks')} != {t.num_rows} rows in {rel}")
    return problems


def stats_problems(root: Path, features: dict) -> list[str]:
    rel = "meta/stats.json"
    try:
        stats = json.loads((root / rel).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        return [f"{rel}: unreadable ({exc})"]
    problems = []
    for key, feat in features.items():
        if key in layout.INDEX_COLUMNS:
            continue
        st = stats.get(key)
        if st is None:
            problems.append(f"{rel}: no stats for {key!r}")
            continue
        missing = [k for k in STAT_KEYS if k not in st]
        if missing:
            problems.append(f"{rel}: {key!r} lacks {', '.join(missing)}")
            continue
        want = _stat_shape(feat)
        for k in STAT_KEYS[:4]:
            got = np.asarray(st[k], dtype=np.float64)
            if got.shape != want:
                problems.append(f"{rel}: {key!r} {k} has shape {list(got.shape)}, the feature's is {list(want)}")
                break
            if feat["dtype"] == "video" and not ((got >= 0) & (got <= 1)).all():
                problems.append(f"{rel}: {key!r} {k} is not in [0, 1] (LeRobot's image stats are of frames / 255)")
                break
        if np.asarray(st["count"]).shape != (1,):
            problems.append(f"{rel}: {key!r} count is not a list of one number")
    return problems


def contract_problems(root: str | Path) -> list[str]:
    """Every point of the LeRobot contract the dataset at `root` breaks, as 'path: what is wrong'."""
    root = Path(root)
    info = json.loads((root / "meta" / "info.json").read_text())
    problems = []
    if not isinstance(info.get("fps"), int):
        problems.append(f"meta/info.json: fps {info.get('fps')!r} is not an integer (LeRobot declares fps an int)")
    features = info.get("features", {})
    for key, feat in features.items():
        if feat["dtype"] == "video":
            if list(feat.get("names") or []) != list(layout.VIDEO_NAMES) or len(feat["shape"]) != 3:
                problems.append(f"meta/info.json: video {key!r} has names {feat.get('names')} (shape {feat['shape']}); "
                                f"LeRobot needs {list(layout.VIDEO_NAMES)}")
        elif key not in layout.INDEX_COLUMNS and feat.get("names") is not None and len(feat["names"]) != feat["shape"][0]:
            problems.append(f"meta/info.json: {key!r} has {len(feat['names'])} names for shape {feat['shape']}")
    data = sorted((root / "data").rglob("*.parquet")) if (root / "data").is_dir() else []
    if data:  # every shard's file is written by the same code: the first one's schema stands for all
        schema = pq.read_schema(data[0])
        rel = data[0].relative_to(root).as_posix()
        for key, feat in features.items():
            if feat["dtype"] == "video":
                continue
            if key not in schema.names:
                problems.append(f"{rel}: no column for feature {key!r}")
                continue
            p = column_problem(key, schema.field(key).type, feat)
            if p:
                problems.append(f"{rel}: {p}")
    return problems + tasks_problems(root, info) + stats_problems(root, features)
