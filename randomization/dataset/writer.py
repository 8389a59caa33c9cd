"""Write episodes as atomic shards, then finalize the dataset's global metadata.

Order of operations (crash safety): every file of a shard is written under a temporary name,
fsync'ed and renamed into place; the shard's manifest (sizes and sha256 of those files) is written
last, the same way. A shard without a verifying manifest is incomplete and is simply written again
on resume; one with a verifying manifest is never touched. `finalize` derives everything global
(frame `index`, totals, stats, tasks) from the manifests, so it can be re-run at any time.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from assets.files import atomic_replace, write_json_atomic
from randomization.dataset import layout
from randomization.dataset.manifest import file_entry, load_manifest, verify_files
from randomization.dataset.video import VideoWriter, read_video


@dataclass
class EpisodeRecord:
    """One finished episode: per-key arrays with time first, and JSON-able metadata."""

    episode_index: int
    task_index: int
    instruction: str
    frames: dict[str, np.ndarray]
    meta: dict = field(default_factory=dict)
    draw_index: int | None = None  # the factory's per-task draw (seed stream) this episode came from
    # Per frame, what the sensor's optics were given (tacsim.gelsight.record.TouchRecord, or its row as
    # touch_record.encode makes it): the shard's touch record (touch_record.py) when every episode has one.
    touch: list | None = None
    # Per frame, what the cameras were shown (pose_record.PoseTrack: every drawing entity's and view camera's
    # pose, visibilities, free colours): the shard's pose record (pose_record.py) when every episode has one.
    poses: object | None = None

    @property
    def length(self) -> int:
        return len(next(iter(self.frames.values())))


def _tmp(path: Path) -> Path:
    return path.with_name(f".tmp-{path.name}")


def _write_parquet(table: pa.Table, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp(path)
    pq.write_table(table, tmp, compression="zstd")
    atomic_replace(tmp, path)


def _numeric_column(arr: np.ndarray, feat: layout.Feature) -> pa.Array:
    flat = np.ascontiguousarray(arr.reshape(len(arr), -1).astype(feat.dtype))
    width = flat.shape[1]
    if feat.shape == (1,) or feat.shape == ():
        return pa.array(flat[:, 0])
    return pa.FixedSizeListArray.from_arrays(pa.array(flat.reshape(-1)), width)


def video_stats(videos) -> dict:
    """Per-channel sums over every pixel of uint8 (T, H, W, 3) frame arrays, in [0, 1] units (LeRobot's image
    stats); `count` is the number of frames, `pixels` the number of pixels summed per channel.

    Exact, from a 256-bin histogram per channel. OpenCV's calcHist takes ~0.05 ms a 240 x 320 frame, numpy's
    bincount ~0.3-0.5 (it copies each channel first), summing the pixels as int64 ~18 ms."""
    import cv2
    hist = np.zeros((3, 256), np.int64)
    frames = 0
    for v in videos:
        frames += len(v)
        if not len(v):
            continue
        h, w = v.shape[1], v.shape[2]
        # calcHist counts in float32, exact below 2**24 a bin: a block never holds more pixels than that.
        step = max(1, min(16, (1 << 24) // (h * w)))
        for start in range(0, len(v), step):
            block = np.ascontiguousarray(v[start:start + step], np.uint8).reshape(-1, w, 3)
            for c in range(3):
                hist[c] += cv2.calcHist([block], [c], None, [256], [0, 256]).reshape(-1).astype(np.int64)
    values = np.arange(256, dtype=np.int64)
    seen = hist > 0
    return {"count": int(frames), "pixels": int(hist[0].sum()), "sum": (hist @ values / 255).tolist(),
            "sumsq": (hist @ (values * values) / 255 ** 2).tolist(),
            "min": [float(np.flatnonzero(r)[0]) / 255 if r.any() else 0.0 for r in seen],
            "max": [float(np.flatnonzero(r)[-1]) / 255 if r.any() else 0.0 for r in seen]}


def shard_stats(episodes: list[EpisodeRecord], features: list[layout.Feature]) -> dict:
    """Mergeable statistics per feature: count, sum, sum of squares, min, max, per element for numeric
    features, per channel (over every pixel, in [0, 1]) for videos, with `pixels` the number summed."""
    out = {}
    for f in features:
        if f.is_video:
            out[f.key] = video_stats(e.frames[f.key] for e in episodes)
            continue
        a = np.concatenate([e.frames[f.key].reshape(e.length, -1).astype(np.float64) for e in episodes])
        out[f.key] = {"count": int(len(a)), "sum": a.sum(0).tolist(), "sumsq": (a * a).sum(0).tolist(),
                      "min": a.min(0).tolist(), "max": a.max(0).tolist()}
    return out


def write_shard(root: Path, shard: int, episodes: list[EpisodeRecord], features: list[layout.Feature],
                fps: float, manifest_extra: dict, tactile_compression: str = "fast",
                lossless_cameras: bool = True, copied_videos: dict | None = None,
                copied_records: dict | None = None) -> dict:
    """Write one shard of finished episodes (possibly none, if all failed) and its manifest.

    ``tactile_compression``: the lossless streams' x264 preset, "fast" or "small" (``video.LOSSLESS_PRESETS``).
    ``lossless_cameras`` False stores the camera streams as tacsim did before issue 30 (H.264 yuv420p crf 20,
    a few times fewer camera bytes, decoded frames off the render by ~1.5 DN), declared as such; the touch
    stream is lossless either way.

    ``copied_videos`` {key: (mp4 path, its stats entry)}: video streams whose file already holds these
    episodes' frames back to back (a retouch's unchanged cameras): copied, not encoded, and absent from
    the episodes' frames.

    ``copied_records`` {"touch_record" | "pose_record": (file path, its manifest entry)}: per-frame record files
    that already hold these episodes' frames in this order (a retouch's record: what the optics were given does
    not change with the sensor): copied, not encoded again; the episodes then carry none of their own."""
    root = Path(root)
    copied_videos = copied_videos or {}
    copied_records = copied_records or {}
    rels: list[str] = []
    feats = {f.key: f for f in features}
    chunk, file_index = layout.shard_location(shard)
    total = sum(e.length for e in episodes)
    lossless = {f.key: lossless_cameras or f.key == layout.TACTILE_VIDEO_KEY for f in features if f.is_video}
    touch = poses = None
    if episodes:
        # Frames: the provisional `index` is shard-local; finalize() makes it global.
        cols: dict[str, list] = {k: [] for k in layout.INDEX_COLUMNS}
        offset = 0
        for e in episodes:
            n = e.length
            fi = np.arange(n, dtype=np.int64)
            cols["timestamp"].append((fi / fps).astype(np.float32))
            cols["frame_index"].append(fi)
            cols["episode_index"].append(np.full(n, e.episode_index, np.int64))
            cols["index"].append(offset + fi)
            cols["task_index"].append(np.full(n, e.task_index, np.int64))
            offset += n
        arrays = {k: pa.array(np.concatenate(v)) for k, v in cols.items()}
        for f in features:
            if not f.is_video:
                arrays[f.key] = _numeric_column(np.concatenate([e.frames[f.key] for e in episodes]), f)
        rel = layout.data_path(shard)
        _write_parquet(pa.table(arrays), root / rel)
        rels.append(rel)
        # Videos: the shard's episodes back to back; episode meta records where each one sits.
        spans: dict[str, list[tuple[float, float]]] = {}
        for f in features:
            if not f.is_video:
                continue
            rel = layout.video_path(f.key, shard)
            path = root / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            if f.key in copied_videos:
                shutil.copyfile(copied_videos[f.key][0], _tmp(path))
                atomic_replace(_tmp(path), path)
                ends = np.cumsum([e.length for e in episodes])
                spans[f.key] = [((end - e.length) / fps, end / fps) for e, end in zip(episodes, ends)]
                rels.append(rel)
                continue
            h, w = f.shape[:2]
            vw = VideoWriter(_tmp(path), fps, h, w, lossless=lossless[f.key], lossless_compression=tactile_compression)
            spans[f.key] = []
            for e in episodes:
                start = vw.frames
                for img in e.frames[f.key]:
                    vw.add(img)
                spans[f.key].append((start / fps, vw.frames / fps))
            vw.close()
            atomic_replace(_tmp(path), path)
            rels.append(rel)
        ep_cols: dict[str, list] = {"episode_index": [], "tasks": [], "length": [], "data/chunk_index": [],
                                    "data/file_index": [], "dataset_from_index": [], "dataset_to_index": [],
                                    "meta/json": []}
        if all(e.draw_index is not None for e in episodes):
            ep_cols["draw_index"] = []
        offset = 0
        for i, e in enumerate(episodes):
            ep_cols["episode_index"].append(e.episode_index)
            if "draw_index" in ep_cols:
                ep_cols["draw_index"].append(e.draw_index)
            ep_cols["tasks"].append([e.instruction])
            ep_cols["length"].append(e.length)
            ep_cols["data/chunk_index"].append(chunk)
            ep_cols["data/file_index"].append(file_index)
            ep_cols["dataset_from_index"].append(offset)
            ep_cols["dataset_to_index"].append(offset + e.length)
            ep_cols["meta/json"].append(json.dumps(e.meta, sort_keys=True))
            offset += e.length
            for key, sp in spans.items():
                for name, val in (("chunk_index", chunk), ("file_index", file_index),
                                  ("from_timestamp", sp[i][0]), ("to_timestamp", sp[i][1])):
                    ep_cols.setdefault(f"videos/{key}/{name}", []).append(val)
        rel = layout.episodes_path(shard)
        _write_parquet(pa.table(ep_cols), root / rel)
        rels.append(rel)
        touch = (_copy_side_record(root, layout.record_path(shard), *copied_records["touch_record"])
                 if "touch_record" in copied_records else _write_touch_record(root, shard, episodes))
        if touch:
            rels.append(touch["path"])
        poses = (_copy_side_record(root, layout.pose_record_path(shard), *copied_records["pose_record"])
                 if "pose_record" in copied_records else _write_pose_record(root, shard, episodes))
        if poses:
            rels.append(poses["path"])
    manifest = {
        "shard": shard, "fps": fps, "frames": total, "format": layout.TACSIM_FORMAT,
        "episodes": [{"episode_index": e.episode_index, "length": e.length, "task_index": e.task_index,
                      "instruction": e.instruction, "success": bool(e.meta.get("success", True)),
                      **({"draw_index": e.draw_index} if e.draw_index is not None else {})}
                     for e in episodes],
        "features": {k: f.to_info(fps, lossless.get(k, True)) for k, f in feats.items()},
        "stats": {**shard_stats(episodes, [f for f in features if f.key not in copied_videos]),
                  **{k: v[1] for k, v in copied_videos.items()}} if episodes else {},
        "files": [file_entry(root, r) for r in rels],
        "index_offset": 0,
        **({"touch_record": touch} if touch else {}),
        **({"pose_record": poses} if poses else {}),
        **manifest_extra,
    }
    write_json_atomic(root / layout.manifest_path(shard), manifest)
    return manifest


def _write_touch_record(root: Path, shard: int, episodes: list[EpisodeRecord]) -> dict | None:
    """The shard's touch record file when its episodes carry one (all or none of them); returns the
    manifest's `touch_record` entry."""
    from randomization.dataset import touch_record
    return _write_side_record(root, layout.record_path(shard), [e.touch for e in episodes], episodes, touch_record,
                              "one touch record per frame")


def _write_pose_record(root: Path, shard: int, episodes: list[EpisodeRecord]) -> dict | None:
    """The shard's pose record file when its episodes carry one (all or none of them); returns the
    manifest's `pose_record` entry."""
    from randomization.dataset import pose_record
    return _write_side_record(root, layout.pose_record_path(shard), [e.poses for e in episodes], episodes, pose_record,
                              "one scene state per frame")


def _copy_side_record(root: Path, rel: str, src: Path, entry: dict) -> dict:
    """A source shard's record file copied under this shard's name, crash-safely; its manifest entry."""
    path = root / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, _tmp(path))
    atomic_replace(_tmp(path), path)
    return {"format": entry["format"], "path": rel}


def _write_side_record(root: Path, rel: str, tracks: list, episodes: list[EpisodeRecord], module,
                       what: str) -> dict | None:
    """One per-frame record file beside the shard's data (`module`: touch_record or pose_record, each with
    record_table, write_record and RECORD_FORMAT), written crash-safely; None when no episode carries one."""
    have = [t is not None for t in tracks]
    if not any(have):
        return None
    if not all(have) or any(len(t) != e.length for t, e in zip(tracks, episodes)):
        raise ValueError(f"every episode of a shard needs {what}, or none has any")
    path = root / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    module.write_record(module.record_table(tracks), _tmp(path))
    atomic_replace(_tmp(path), path)
    return {"format": module.RECORD_FORMAT, "path": rel}


def shard_is_complete(root: Path, shard: int, check_hash: bool = True) -> bool:
    m = load_manifest(Path(root), layout.manifest_path(shard))
    return m is not None and not verify_files(Path(root), m["files"], check_hash=check_hash)


def list_manifests(root: Path, problems: list[str] | None = None) -> list[dict]:
    """Every readable shard manifest, in shard order.

    A manifest that is not valid JSON (truncated or damaged on disk: tacsim writes them atomically) is
    left out, so its shard counts as unfinished and the same generate command writes it again; its
    path and what is wrong are appended to `problems` when given (validate names it)."""
    d = Path(root) / "meta" / "manifests"
    if not d.is_dir():
        return []
    out = []
    for p in sorted(d.glob("shard-*.json")):
        try:
            m = json.loads(p.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            if problems is not None:
                problems.append(f"{p.relative_to(root).as_posix()}: not a readable manifest ({type(exc).__name__}: "
                                f"{exc}); run the same generate command to rewrite its shard")
            continue
        out.append(m)
    return sorted(out, key=lambda m: m["shard"])


def _reindex_shard(root: Path, m: dict, offset: int, first_episode: int) -> dict:
    """Rewrite a shard's frame `index` / dataset_from_index columns to start at `offset`, and its
    episodes' `episode_index` to first_episode, first_episode + 1, ... (in the shard's order)."""
    data_rel, ep_rel = layout.data_path(m["shard"]), layout.episodes_path(m["shard"])
    renumber = {e["episode_index"]: first_episode + i for i, e in enumerate(m["episodes"])}
    t = pq.read_table(root / data_rel)
    local = t.column("index").to_numpy() - m["index_offset"]
    t = t.set_column(t.schema.get_field_index("index"), "index", pa.array(local + offset))
    old_ep = t.column("episode_index").to_numpy()
    t = t.set_column(t.schema.get_field_index("episode_index"), "episode_index",
                     pa.array(np.array([renumber[int(x)] for x in old_ep], np.int64)))
    _write_parquet(t, root / data_rel)
    e = pq.read_table(root / ep_rel)
    for name in ("dataset_from_index", "dataset_to_index"):
        col = e.column(name).to_numpy() - m["index_offset"] + offset
        e = e.set_column(e.schema.get_field_index(name), name, pa.array(col))
    e = e.set_column(e.schema.get_field_index("episode_index"), "episode_index",
                     pa.array(np.array([renumber[int(x)] for x in e.column("episode_index").to_numpy()], np.int64)))
    _write_parquet(e, root / ep_rel)
    m = dict(m, index_offset=offset, episodes=[dict(x, episode_index=renumber[x["episode_index"]]) for x in m["episodes"]])
    m["files"] = [file_entry(root, f["path"]) if f["path"] in (data_rel, ep_rel) else f for f in m["files"]]
    write_json_atomic(root / layout.manifest_path(m["shard"]), m)
    return m


def upgrade_manifest(root: Path, m: dict) -> dict | None:
    """A format-1 shard manifest in format 2, or None if it is current: feature declarations as
    ``layout.upgrade_feature``, and per-channel stats of each video, decoded from the shard's file (format 1
    kept none). Only metadata changes: the frame rows already hold what the flat declarations say."""
    if m.get("format", 1) >= layout.TACSIM_FORMAT:
        return None
    features = {k: layout.upgrade_feature(k, f, m["fps"]) for k, f in m["features"].items()}
    stats = dict(m.get("stats", {}))
    if m["frames"]:
        for k, f in features.items():
            if f["dtype"] == "video" and k not in stats:
                stats[k] = video_stats([read_video(Path(root) / layout.video_path(k, m["shard"]))])
    return dict(m, features=features, stats=stats, format=layout.TACSIM_FORMAT)


def merge_stats(parts: list[dict], feature: dict) -> dict:
    """stats.json's entry for one feature from its shards' mergeable sums, in the feature's shape: (D,) for a
    numeric feature, (3, 1, 1) per channel in [0, 1] for a video (LeRobot's image stats); count [frames]."""
    n = sum(p["count"] for p in parts)
    denom = sum(p["pixels"] for p in parts) if feature["dtype"] == "video" else n
    s = np.sum([p["sum"] for p in parts], axis=0)
    ss = np.sum([p["sumsq"] for p in parts], axis=0)
    mean = s / denom
    out = {"mean": mean, "std": np.sqrt(np.maximum(ss / denom - mean ** 2, 0)),
           "min": np.min([p["min"] for p in parts], axis=0), "max": np.max([p["max"] for p in parts], axis=0)}
    shape = (3, 1, 1) if feature["dtype"] == "video" else tuple(feature["shape"])
    out = {k: np.asarray(v, np.float64).reshape(shape).tolist() for k, v in out.items()}
    out["count"] = [int(n)]
    return out


def tasks_table(tasks: list[str]) -> pa.Table:
    """meta/tasks.parquet as LeRobot writes it with pandas: a `task_index` column and the task strings as the
    DataFrame's index, named `task` (stored as a column plus the pandas metadata that makes it the index;
    LeRobot reads the text of task i as ``tasks.iloc[i].name``). Written without pandas."""
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                            "metadata": {"encoding": "UTF-8"}}],
        "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
                     "metadata": None},
                    {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object",
                     "metadata": None}],
        "creator": {"library": "pyarrow", "version": pa.__version__}, "pandas_version": "2.2.3"}
    t = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks, pa.string())})
    return t.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})


def finalize(root: Path, info_extra: dict | None = None, *, frames_untouched: bool = False) -> dict:
    """Global metadata from the shard manifests: frame index, meta/info.json, stats.json, tasks.parquet.

    Format-1 manifests are upgraded first (``upgrade_manifest``). With ``frames_untouched`` (what
    ``tacsim dataset upgrade`` asks), a dataset whose frame rows would need renumbering is refused
    (ValueError) instead of rewritten. meta/info.json is written last: it carries the format marker."""
    root = Path(root)
    manifests = list_manifests(root)
    if not manifests:
        raise ValueError(f"{root} holds no shard manifests; nothing to finalize")
    for i, m in enumerate(manifests):
        up = upgrade_manifest(root, m)
        if up is not None:
            write_json_atomic(root / layout.manifest_path(m["shard"]), up)
            manifests[i] = up
    offset = 0
    tasks: dict[int, str] = {}
    features: dict = {}
    fps = manifests[0]["fps"]
    episodes = 0
    for i, m in enumerate(manifests):
        # Episodes are numbered 0..N-1 in shard order: a shard's provisional numbers (the factory's
        # draws, with gaps where an expert failed) become consecutive, as loaders expect.
        consecutive = [e["episode_index"] for e in m["episodes"]] == list(range(episodes, episodes + len(m["episodes"])))
        if m["frames"] and (m["index_offset"] != offset or not consecutive):
            if frames_untouched:
                raise ValueError(f"{root}: shard {m['shard']}'s frame rows are not numbered as a finished dataset's "
                                 "(an unfinished generate run?); run the same generate command to finish it")
            m = manifests[i] = _reindex_shard(root, m, offset, episodes)
        offset += m["frames"]
        episodes += len(m["episodes"])
        for e in m["episodes"]:
            tasks[e["task_index"]] = e["instruction"]
        for k, f in m["features"].items():
            # A video some shard stores lossy (merged from before issue 30) is declared lossy: what
            # info.json says of a stream holds for all of its files.
            if k not in layout.lossy_video_keys(features):
                features[k] = f
    total_frames = offset
    # LeRobot finds task i's text at row i of tasks.parquet, so every index up to the last has a row: a task
    # whose every draw failed (no episode carries its index) gets its name from its shards' manifests.
    names = {m["task_index"]: m.get("task") for m in manifests if "task_index" in m}
    task_rows = [tasks.get(i) or names.get(i) or f"task {i} (no episodes)" for i in range(max(tasks, default=-1) + 1)]
    # Statistics merged across shards, in each feature's shape, as LeRobot's stats.json.
    stats = {}
    for key, feat in features.items():
        parts = [m["stats"][key] for m in manifests if key in m.get("stats", {})]
        if parts:
            stats[key] = merge_stats(parts, feat)
    # The touch record (touch_record.py) when every shard with frames has one.
    framed = [m for m in manifests if m["frames"]]
    touch = framed and all("touch_record" in m for m in framed)
    poses = framed and all("pose_record" in m for m in framed)
    all_features = dict(features)
    for k, dt in (("timestamp", "float32"), ("frame_index", "int64"), ("episode_index", "int64"),
                  ("index", "int64"), ("task_index", "int64")):
        all_features[k] = {"dtype": dt, "shape": [1], "names": None}
    info = {
        "codebase_version": layout.CODEBASE_VERSION, "tacsim_format": layout.TACSIM_FORMAT,
        "robot_type": layout.ROBOT_TYPE, "fps": layout.info_fps(fps),
        "total_episodes": episodes, "total_frames": total_frames, "total_tasks": len(task_rows),
        "chunks_size": layout.CHUNK_SIZE, "data_files_size_in_mb": layout.DATA_FILES_SIZE_IN_MB,
        "video_files_size_in_mb": layout.VIDEO_FILES_SIZE_IN_MB, "data_path": layout.DATA_PATH,
        "video_path": layout.VIDEO_PATH, "splits": {"train": f"0:{episodes}"},
        "features": all_features, "total_shards": len(manifests),
        "shards": [m["shard"] for m in manifests],
        **({"tacsim_touch_record": {"format": framed[0]["touch_record"]["format"], "path": layout.RECORD_PATH}}
           if touch else {}),
        **({"tacsim_pose_record": {"format": framed[0]["pose_record"]["format"], "path": layout.POSE_RECORD_PATH}}
           if poses else {}),
        **(info_extra or {}),
    }
    write_json_atomic(root / "meta" / "stats.json", stats)
    _write_parquet(tasks_table(task_rows), root / "meta" / "tasks.parquet")
    write_json_atomic(root / "meta" / "info.json", info)
    return info


def clean_partial(root: Path) -> int:
    """Remove leftover temporary files of interrupted writes; returns how many."""
    n = 0
    for p in Path(root).rglob(".tmp-*"):
        p.unlink()
        n += 1
    return n
