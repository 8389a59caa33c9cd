"""Read a tacsim/LeRobot v3 dataset back: frames, episodes, and a PyTorch dataset with action chunks."""

from __future__ import annotations

import json
from collections import OrderedDict
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from randomization.dataset import layout
from randomization.dataset.video import read_video
from randomization.dataset.writer import list_manifests


class DatasetReader:
    """Random access to frames. Videos are decoded a shard file at a time (a small LRU cache).

    Reads both tacsim dataset formats the same way: a format-1 dataset (`format` 1, before the LeRobot
    contract; ``tacsim dataset upgrade`` rewrites its metadata) declares the markers (N, 2) but stores them
    flat, and is read with them flat, as format 2 declares them. Everything else reads identically: the
    task texts are tasks.parquet's `task` column in both (format 2 marks it as the pandas index)."""

    def __init__(self, root: str | Path, cache_files: int = 4):
        self.root = Path(root)
        info_path = self.root / "meta" / "info.json"
        if not info_path.is_file():
            raise FileNotFoundError(f"{self.root} is not a dataset (no meta/info.json)")
        self.info = json.loads(info_path.read_text())
        self.format = int(self.info.get("tacsim_format", 1))
        self.fps = self.info["fps"]
        self.features = {k: (layout.upgrade_feature(k, v, self.fps) if self.format < layout.TACSIM_FORMAT else v)
                         for k, v in self.info["features"].items() if k not in layout.INDEX_COLUMNS}
        self.video_keys = [k for k, v in self.features.items() if v["dtype"] == "video"]
        self.numeric_keys = [k for k, v in self.features.items() if v["dtype"] != "video"]
        manifests = [m for m in list_manifests(self.root) if m["frames"]]
        tables, shard_of_row, row_in_shard = [], [], []
        for m in manifests:
            t = pq.read_table(self.root / layout.data_path(m["shard"]))
            tables.append(t)
            shard_of_row.append(np.full(t.num_rows, m["shard"]))
            row_in_shard.append(np.arange(t.num_rows))
        self.table = pa.concat_tables(tables) if tables else None
        self._shard = np.concatenate(shard_of_row) if tables else np.zeros(0, int)
        self._row = np.concatenate(row_in_shard) if tables else np.zeros(0, int)
        self._cols = {k: self._column(k) for k in (*layout.INDEX_COLUMNS, *self.numeric_keys)}
        # shard -> its touch record file (touch_record.py), for the shards that have one
        self._touch = {m["shard"]: self.root / m["touch_record"]["path"] for m in manifests if m.get("touch_record")}
        # shard -> its pose record file (pose_record.py), for the shards that have one
        self._poses = {m["shard"]: self.root / m["pose_record"]["path"] for m in manifests if m.get("pose_record")}
        self.episodes = {}
        for m in manifests:
            e = pq.read_table(self.root / layout.episodes_path(m["shard"])).to_pylist()
            for row in e:
                self.episodes[row["episode_index"]] = row
        self._video_cache: OrderedDict = OrderedDict()
        self._cache_files = cache_files

    def _column(self, key: str) -> np.ndarray:
        col = self.table.column(key)
        shape = self.features[key]["shape"] if key in self.features else [1]
        if pa.types.is_fixed_size_list(col.type):
            flat = col.combine_chunks().flatten().to_numpy()
            return flat.reshape(len(col), *shape)
        return col.to_numpy()

    def __len__(self) -> int:
        return 0 if self.table is None else self.table.num_rows

    def _video(self, key: str, shard: int) -> np.ndarray:
        ck = (key, shard)
        if ck not in self._video_cache:
            self._video_cache[ck] = read_video(self.root / layout.video_path(key, shard))
            while len(self._video_cache) > self._cache_files * max(1, len(self.video_keys)):
                self._video_cache.popitem(last=False)
        self._video_cache.move_to_end(ck)
        return self._video_cache[ck]

    def frame(self, i: int) -> dict:
        out = {k: np.array(v[i]) for k, v in self._cols.items()}
        for key in self.video_keys:
            out[key] = self._video(key, int(self._shard[i]))[int(self._row[i])].copy()
        return out

    def episode_frames(self, episode_index: int) -> np.ndarray:
        """Row numbers of one episode, in order."""
        return np.flatnonzero(self._cols["episode_index"] == episode_index)

    def episode(self, episode_index: int) -> dict:
        rows = self.episode_frames(episode_index)
        if len(rows) == 0:
            raise KeyError(f"no episode {episode_index} in {self.root}")
        out = {k: v[rows] for k, v in self._cols.items()}
        for key in self.video_keys:
            vid = self._video(key, int(self._shard[rows[0]]))
            out[key] = vid[self._row[rows]]
        return out

    def episode_meta(self, episode_index: int) -> dict:
        return json.loads(self.episodes[episode_index]["meta/json"])

    @property
    def has_touch_record(self) -> bool:
        """Every shard with frames stores the touch record (what the sensor's optics were given)."""
        return len(self) > 0 and set(self._touch) == set(int(x) for x in np.unique(self._shard))

    def touch_records(self, episode_index: int) -> list:
        """The episode's TouchRecords (tacsim.gelsight.record), one per frame.

        Raises:
            KeyError: no such episode.
            TouchRecordError: its shard stores no touch record (a corpus made before issue 32 or with
                --no-touch-record) or a malformed one.
        """
        from randomization.dataset.touch_record import TouchRecordError, read_records
        rows = self.episode_frames(episode_index)
        if len(rows) == 0:
            raise KeyError(f"no episode {episode_index} in {self.root}")
        shard = int(self._shard[rows[0]])
        if shard not in self._touch:
            raise TouchRecordError(f"{self.root}: episode {episode_index} (shard {shard}) has no touch record: the "
                                   "dataset was made before issue 32 or with --no-touch-record; make it again with "
                                   "`tacsim generate` to record it")
        records = read_records(self._touch[shard])
        return [records[r] for r in self._row[rows]]


    @property
    def has_pose_record(self) -> bool:
        """Every shard with frames stores the pose record (what the cameras were shown)."""
        return len(self) > 0 and set(self._poses) == set(int(x) for x in np.unique(self._shard))

    def pose_track(self, episode_index: int):
        """The episode's scene states (a pose_record.PoseTrack: layout, one float32 state per frame).

        Raises:
            KeyError: no such episode.
            PoseRecordError: its shard stores no pose record (a corpus made before it was recorded or with
                --no-pose-record) or a malformed one.
        """
        from randomization.dataset.pose_record import PoseRecordError, PoseTrack, read_states
        rows = self.episode_frames(episode_index)
        if len(rows) == 0:
            raise KeyError(f"no episode {episode_index} in {self.root}")
        shard = int(self._shard[rows[0]])
        if shard not in self._poses:
            raise PoseRecordError(f"{self.root}: episode {episode_index} (shard {shard}) has no pose record: the "
                                  "dataset was made before it was recorded or with --no-pose-record; make it again "
                                  "with `tacsim generate` to record it")
        lay, states = read_states(self._poses[shard])
        return PoseTrack(lay, states[self._row[rows]])


class ActionChunkDataset:
    """PyTorch-style dataset: every stream at frame t plus the chunk of H actions t..t+H-1.

    Past an episode's end the chunk repeats the last action and `action_is_pad` marks those steps
    (the convention of LeRobot's delta timestamps). Returns numpy arrays; torch's default collate
    turns them into tensors.
    """

    def __init__(self, root: str | Path, horizon: int = 16, action_key: str = "action", keys=None):
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        self.reader = DatasetReader(root)
        if action_key not in self.reader.numeric_keys:
            raise ValueError(f"{root} has no {action_key!r} stream; it has {self.reader.numeric_keys}")
        self.horizon, self.action_key = horizon, action_key
        self.keys = keys
        ep = self.reader._cols["episode_index"]
        self._last = np.empty(len(ep), np.int64)
        for e in np.unique(ep):
            rows = np.flatnonzero(ep == e)
            self._last[rows] = rows[-1]

    def __len__(self) -> int:
        return len(self.reader)

    def __getitem__(self, i: int) -> dict:
        f = self.reader.frame(int(i))
        if self.keys is not None:
            f = {k: f[k] for k in self.keys if k in f}
        steps = np.arange(i, i + self.horizon)
        pad = steps > self._last[i]
        rows = np.minimum(steps, self._last[i])
        f[self.action_key] = self.reader._cols[self.action_key][rows].astype(np.float32)
        f["action_is_pad"] = pad
        return f
