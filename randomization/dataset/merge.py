"""`tacsim dataset merge DIR... --out OUT`: copy shards of several datasets into one, renumbered."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from assets.files import write_json_atomic
from randomization.dataset import layout
from randomization.dataset.manifest import file_entry
from randomization.dataset.validate import controller_target_shards, validate
from randomization.dataset.writer import finalize, list_manifests


def merge(out: str | Path, dirs: list[str | Path]) -> dict:
    """Episode indices and task indices are renumbered; each source must validate first."""
    from assets.outputs import check_out_dir
    out = Path(out)
    check_out_dir(out)  # merge writes a new dataset
    seen: dict[Path, str] = {}
    for d in dirs:
        real = Path(d).resolve()
        if real in seen:
            raise ValueError(f"{d} is given twice (also as {seen[real]}): merging a dataset with itself would "
                             "duplicate every episode; name each source once")
        seen[real] = str(d)
    # Checked before anything is written: a refused merge leaves no half-made folder behind.
    infos = {str(Path(d)): json.loads((Path(d) / "meta" / "info.json").read_text())
             for d in dirs if (Path(d) / "meta" / "info.json").is_file()}
    sensors = {d: info.get("tacsim_sensor") for d, info in infos.items()}
    if len({str((v or {}).get("id")) for v in sensors.values()}) > 1:
        named = ", ".join(f"{k}: {(v or {}).get('id', 'not recorded (made before sensor ids)')}"
                          for k, v in sensors.items())
        raise ValueError(f"the datasets were made with different sensor models ({named}); a merged corpus would "
                         "mix two kinds of touch images: regenerate them with one tacsim")
    _check_controller_target(dirs)
    fps = None
    tasks: dict[str, int] = {}
    shard_out, ep_offset = 0, 0
    for d in dirs:
        d = Path(d)
        problems = validate(d)
        if problems:
            raise ValueError(f"{d} does not validate ({problems[0]}); fix or regenerate it before merging")
        info = infos[str(d)]  # it exists: d validated
        if fps is None:
            fps = info["fps"]
        elif info["fps"] != fps:
            raise ValueError(f"{d} runs at {info['fps']} fps, the others at {fps}: cannot merge")
        max_ep = -1
        for m in list_manifests(d):
            remap_task = {}
            for e in m["episodes"]:
                remap_task[e["task_index"]] = tasks.setdefault(e["instruction"], len(tasks))
            new = dict(m, shard=shard_out, index_offset=0)
            rels = []
            if m["frames"]:
                t = pq.read_table(d / layout.data_path(m["shard"]))
                ep = t.column("episode_index").to_numpy()
                max_ep = max(max_ep, int(ep.max()))
                t = t.set_column(t.schema.get_field_index("episode_index"), "episode_index", pa.array(ep + ep_offset))
                ti = t.column("task_index").to_numpy()
                t = t.set_column(t.schema.get_field_index("task_index"), "task_index",
                                 pa.array([remap_task[int(x)] for x in ti], pa.int64()))
                t = t.set_column(t.schema.get_field_index("index"), "index",
                                 pa.array(t.column("index").to_numpy() - m["index_offset"]))
                (out / layout.data_path(shard_out)).parent.mkdir(parents=True, exist_ok=True)
                pq.write_table(t, out / layout.data_path(shard_out), compression="zstd")
                rels.append(layout.data_path(shard_out))
                e = pq.read_table(d / layout.episodes_path(m["shard"]))
                c, f = layout.shard_location(shard_out)
                cols = {n: e.column(n) for n in e.column_names}
                cols["episode_index"] = pa.array(e.column("episode_index").to_numpy() + ep_offset)
                cols["dataset_from_index"] = pa.array(e.column("dataset_from_index").to_numpy() - m["index_offset"])
                cols["dataset_to_index"] = pa.array(e.column("dataset_to_index").to_numpy() - m["index_offset"])
                for n in list(cols):
                    if n.endswith("/chunk_index"):
                        cols[n] = pa.array([c] * e.num_rows)
                    elif n.endswith("/file_index"):
                        cols[n] = pa.array([f] * e.num_rows)
                (out / layout.episodes_path(shard_out)).parent.mkdir(parents=True, exist_ok=True)
                pq.write_table(pa.table(cols), out / layout.episodes_path(shard_out), compression="zstd")
                rels.append(layout.episodes_path(shard_out))
                for key, feat in m["features"].items():
                    if feat["dtype"] == "video":
                        dst = out / layout.video_path(key, shard_out)
                        dst.parent.mkdir(parents=True, exist_ok=True)
                        shutil.copyfile(d / layout.video_path(key, m["shard"]), dst)
                        rels.append(layout.video_path(key, shard_out))
                if m.get("touch_record"):  # rows follow the frames, which keep their order
                    dst = out / layout.record_path(shard_out)
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(d / m["touch_record"]["path"], dst)
                    rels.append(layout.record_path(shard_out))
                    new["touch_record"] = dict(m["touch_record"], path=layout.record_path(shard_out))
                if m.get("pose_record"):  # the same: one row per frame, in the frames' order
                    dst = out / layout.pose_record_path(shard_out)
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(d / m["pose_record"]["path"], dst)
                    rels.append(layout.pose_record_path(shard_out))
                    new["pose_record"] = dict(m["pose_record"], path=layout.pose_record_path(shard_out))
            new["episodes"] = [dict(e, episode_index=e["episode_index"] + ep_offset,
                                    task_index=remap_task[e["task_index"]]) for e in m["episodes"]]
            new["files"] = [file_entry(out, r) for r in rels]
            new["merged_from"] = {"dir": str(d), "shard": m["shard"]}
            # The shard's task index is the source's; in the merged numbering where its episodes give it.
            new.pop("task_index", None)
            if m["episodes"]:
                new["task_index"] = remap_task[m["episodes"][0]["task_index"]]
            write_json_atomic(out / layout.manifest_path(shard_out), new)
            shard_out += 1
        ep_offset += max_ep + 1
    sensor = next(iter(sensors.values()), None)
    info = finalize(out, {"merged_from": [str(d) for d in dirs], **({"tacsim_sensor": sensor} if sensor else {})})
    return {"out": str(out), "episodes": info["total_episodes"], "frames": info["total_frames"], "shards": shard_out}


def _check_controller_target(dirs) -> None:
    """Refuse a generated corpus from before issue 30 beside one that records the controller target: the
    merge would declare a feature some of its frames lack, which LeRobot cannot load."""
    from tacsim.obs_keys import CONTROLLER_TARGET
    split = {str(d): controller_target_shards(list_manifests(Path(d))) for d in dirs}
    old = [d for d, (have, lack) in split.items() if lack]
    new = [d for d, (have, lack) in split.items() if have]
    if old and new:
        raise ValueError(f"{', '.join(old)} {'was' if len(old) == 1 else 'were'} made before {CONTROLLER_TARGET} was "
                         f"recorded (issue 30), {', '.join(new)} record{'s' if len(new) == 1 else ''} it: regenerate "
                         "the older corpus with `tacsim generate` before merging")
