"""`tacsim dataset validate`: structure, counts, timestamps and hashes; problems name the file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from randomization.dataset import layout
from randomization.dataset.lerobot import contract_problems
from randomization.dataset.manifest import verify_files
from randomization.dataset.video import count_frames
from randomization.dataset.writer import list_manifests


def validate(root: str | Path, check_hash: bool = True) -> list[str]:
    """Every problem found, as 'path: what is wrong'. Empty when the dataset is intact.

    A dataset in an older tacsim format is reported as such, with the `tacsim dataset upgrade` command;
    an intact current one is also checked against the LeRobot contract (randomization.dataset.lerobot)."""
    root = Path(root)
    problems: list[str] = []
    if not root.is_dir():
        return [f"{root}: {'is a file, not a dataset folder' if root.exists() else 'no such folder'}"]
    info_path = root / "meta" / "info.json"
    if not info_path.is_file():
        return ["meta/info.json: missing (not a finalized dataset; run the same generate command to resume)"]
    try:
        info = json.loads(info_path.read_text())
    except json.JSONDecodeError as exc:
        return [f"meta/info.json: not valid JSON ({exc})"]
    if info.get("codebase_version") != layout.CODEBASE_VERSION:
        problems.append(f"meta/info.json: codebase_version {info.get('codebase_version')!r} != {layout.CODEBASE_VERSION!r}")
    old_format = int(info.get("tacsim_format", 1)) < layout.TACSIM_FORMAT
    if old_format:
        problems.append(f"meta/info.json: tacsim dataset format {info.get('tacsim_format', 1)}, from before the LeRobot "
                        f"contract (format {layout.TACSIM_FORMAT}: LeRobotDataset cannot load it); run "
                        f"`tacsim dataset upgrade {root}` (rewrites the metadata only)")
    before = len(problems)
    manifests = list_manifests(root, problems)
    # With a manifest unreadable, info.json cannot be checked against the shards: the manifest is named.
    unreadable_manifest = len(problems) > before
    shards = [m["shard"] for m in manifests]
    if shards != info.get("shards") and not unreadable_manifest:
        problems.append(f"meta/info.json: lists shards {info.get('shards')} but meta/manifests has {shards}")
    # info.json is derived from the manifests by finalize: a hand edit shows here, named as such,
    # instead of as timestamps "wrong" in every parquet file.
    fps = manifests[0]["fps"] if manifests else info.get("fps")
    if manifests and info.get("fps") != fps:
        problems.append(f"meta/info.json: fps {info.get('fps')!r} but the shards were recorded at {fps} (edited by "
                        "hand?); restore it, or re-run the generate command to rewrite the metadata")
    if info.get("robot_type") != layout.ROBOT_TYPE:
        problems.append(f"meta/info.json: robot_type {info.get('robot_type')!r}, tacsim writes {layout.ROBOT_TYPE!r} "
                        "(edited by hand?); restore it")
    frames_total, episodes_total, expected_index = 0, 0, 0
    listed = set()
    for m in manifests:
        file_problems = verify_files(root, m["files"], check_hash=check_hash)
        problems += file_problems
        listed.update(f["path"] for f in m["files"])
        if file_problems or not m["frames"]:
            frames_total += m["frames"]
            episodes_total += len(m["episodes"])
            expected_index += m["frames"]
            continue
        data_rel = layout.data_path(m["shard"])
        try:
            t = pq.read_table(root / data_rel)
        except Exception as exc:  # a damaged file that still matches its manifest cannot happen; be safe
            problems.append(f"{data_rel}: unreadable parquet ({exc})")
            # Count the shard as its manifest says, or info.json's correct totals would be reported wrong too.
            frames_total += m["frames"]
            episodes_total += len(m["episodes"])
            expected_index += m["frames"]
            continue
        n = t.num_rows
        if n != m["frames"]:
            problems.append(f"{data_rel}: {n} rows, manifest says {m['frames']}")
        idx = t.column("index").to_numpy()
        if not np.array_equal(idx, np.arange(expected_index, expected_index + n)):
            problems.append(f"{data_rel}: global index is not contiguous from {expected_index}")
        ep = t.column("episode_index").to_numpy()
        fi = t.column("frame_index").to_numpy()
        ts = t.column("timestamp").to_numpy()
        for e in m["episodes"]:
            sel = ep == e["episode_index"]
            if sel.sum() != e["length"]:
                problems.append(f"{data_rel}: episode {e['episode_index']} has {sel.sum()} frames, manifest says {e['length']}")
                continue
            if not np.array_equal(fi[sel], np.arange(e["length"])):
                problems.append(f"{data_rel}: episode {e['episode_index']} frame_index is not 0..{e['length'] - 1}")
            if not np.array_equal(ts[sel], (np.arange(e["length"]) / fps).astype(np.float32)):
                problems.append(f"{data_rel}: episode {e['episode_index']} timestamps != frame_index / fps")
        for key, feat in m["features"].items():
            if feat["dtype"] != "video":
                continue
            rel = layout.video_path(key, m["shard"])
            try:
                nf = count_frames(root / rel)
            except Exception as exc:
                problems.append(f"{rel}: unreadable video ({exc})")
                continue
            if nf != n:
                problems.append(f"{rel}: {nf} frames, the shard has {n}")
        problems += _touch_record_problems(root, m, fi)
        problems += _pose_record_problems(root, m, fi)
        frames_total += m["frames"]
        episodes_total += len(m["episodes"])
        expected_index += n
    if info.get("total_frames") != frames_total and not unreadable_manifest:
        problems.append(f"meta/info.json: total_frames {info.get('total_frames')} != {frames_total} in the shards")
    if info.get("total_episodes") != episodes_total and not unreadable_manifest:
        problems.append(f"meta/info.json: total_episodes {info.get('total_episodes')} != {episodes_total} in the shards")
    if not problems and episodes_total == 0:
        problems.append("meta/info.json: the dataset holds no episodes (every expert episode failed); nothing can "
                        "train or be viewed: regenerate with --max-draws or --keep-failures, or more --episodes")
    if not old_format and not problems:
        problems += contract_problems(root)
    problems += _mixed_controller_target(manifests)
    framed = [m for m in manifests if m["frames"]]
    if info.get("tacsim_touch_record") and any("touch_record" not in m for m in framed):
        lack = [m["shard"] for m in framed if "touch_record" not in m]
        problems.append(f"meta/info.json: declares a touch record but shard(s) {lack[:5]} have none (edited by hand?); "
                        "re-run the command that made the dataset to rewrite its metadata")
    if info.get("tacsim_pose_record") and any("pose_record" not in m for m in framed):
        lack = [m["shard"] for m in framed if "pose_record" not in m]
        problems.append(f"meta/info.json: declares a pose record but shard(s) {lack[:5]} have none (edited by hand?); "
                        "re-run the command that made the dataset to rewrite its metadata")
    for sub in ("data", "videos", "meta/episodes", "record"):
        for p in sorted((root / sub).rglob("*")) if (root / sub).is_dir() else []:
            if p.is_file() and str(p.relative_to(root)) not in listed:
                problems.append(f"{p.relative_to(root)}: not listed in any shard manifest (stray or leftover file)")
    return problems


def _touch_record_problems(root: Path, m: dict, frame_index: np.ndarray) -> list[str]:
    """A shard's touch record (touch_record.py), when its manifest declares one: listed with the shard's
    files (their sizes and hashes are checked with them), readable, one row per frame in the data's order."""
    from randomization.dataset.touch_record import RECORD_FORMAT, frame_indices
    tr = m.get("touch_record")
    if not tr:
        return []
    rel = tr.get("path", layout.record_path(m["shard"]))
    if rel not in {f["path"] for f in m["files"]}:
        return [f"{layout.manifest_path(m['shard'])}: declares a touch record {rel} it does not list with its files"]
    if tr.get("format") != RECORD_FORMAT:
        return [f"{rel}: touch record format {tr.get('format')!r}, this tacsim reads {RECORD_FORMAT}"]
    try:
        fi = frame_indices(root / rel)
    except Exception as exc:
        return [f"{rel}: unreadable touch record ({exc})"]
    if len(fi) != len(frame_index) or not np.array_equal(fi, frame_index):
        return [f"{rel}: {len(fi)} rows whose frame_index does not follow the shard's {len(frame_index)} frames"]
    return []


def _pose_record_problems(root: Path, m: dict, frame_index: np.ndarray) -> list[str]:
    """A shard's pose record (pose_record.py), when its manifest declares one: listed with the shard's files,
    readable, one row per frame in the data's order."""
    from randomization.dataset.pose_record import RECORD_FORMAT, frame_indices
    pr = m.get("pose_record")
    if not pr:
        return []
    rel = pr.get("path", layout.pose_record_path(m["shard"]))
    if rel not in {f["path"] for f in m["files"]}:
        return [f"{layout.manifest_path(m['shard'])}: declares a pose record {rel} it does not list with its files"]
    if pr.get("format") != RECORD_FORMAT:
        return [f"{rel}: pose record format {pr.get('format')!r}, this tacsim reads {RECORD_FORMAT}"]
    try:
        fi = frame_indices(root / rel)
    except Exception as exc:
        return [f"{rel}: unreadable pose record ({exc})"]
    if len(fi) != len(frame_index) or not np.array_equal(fi, frame_index):
        return [f"{rel}: {len(fi)} rows whose frame_index does not follow the shard's {len(frame_index)} frames"]
    return []


def controller_target_shards(manifests: list[dict]) -> tuple[list[int], list[int]]:
    """The factory's shards with frames (a manifest naming its task: generated, or merged from generated)
    that record the controller target, and those that do not. Imported and synthetic shards name no task:
    a real recording has no impedance target to record, so they are neither."""
    from tacsim.obs_keys import CONTROLLER_TARGET
    factory = [m for m in manifests if "task" in m and m.get("frames")]
    return ([m["shard"] for m in factory if CONTROLLER_TARGET in m.get("features", {})],
            [m["shard"] for m in factory if CONTROLLER_TARGET not in m.get("features", {})])


def _mixed_controller_target(manifests: list[dict]) -> list[str]:
    """A problem when some factory shards record the controller target and others do not (a merge of a
    corpus from before issue 30 with one from after): meta/info.json then declares a feature that some
    frames lack, which LeRobot cannot load."""
    from tacsim.obs_keys import CONTROLLER_TARGET
    have, lack = controller_target_shards(manifests)
    if not (have and lack):
        return []
    return [f"{layout.manifest_path(lack[0])}: shard(s) {lack} were made before {CONTROLLER_TARGET} was recorded "
            f"(issue 30), shard(s) {have} record it: LeRobot cannot load a feature some frames lack; regenerate "
            "the older corpus with `tacsim generate` and merge again"]


def lossy_camera_shards(manifests: list[dict]) -> dict[int, list[str]]:
    """{shard: its video keys stored lossy} over the shards with frames that store any (camera streams
    written before issue 30, H.264 yuv420p crf 20); empty for a corpus today's factory made."""
    out = {}
    for m in manifests:
        keys = layout.lossy_video_keys(m.get("features", {})) if m.get("frames") else []
        if keys:
            out[m["shard"]] = keys
    return out


def notes(root: str | Path) -> list[str]:
    """What a dataset lacks that today's factory records, as 'path: what': not problems (it is still a
    valid LeRobot dataset), but what it cannot be used for.

    A corpus the factory made before issue 30 has no `observation.controller_target`. That is a note,
    not a problem: a CMP pre-training corpus never reads it, and `validate` failing would also refuse it
    to `dataset merge` and make `dataset info` exit 1; policy training is what needs it. Imported real
    recordings lack it legitimately and are not named. Camera streams stored lossy (before issue 30) are
    named too: a policy or CMP trained on them learns from codec error the renders it is evaluated on lack."""
    from tacsim.obs_keys import CONTROLLER_TARGET
    root = Path(root)
    manifests = list_manifests(root, [])
    out = []
    have, lack = controller_target_shards(manifests)
    if lack and not have:  # not all current, nor a mixed corpus (a problem, from validate)
        out.append(f"meta/info.json: made before {CONTROLLER_TARGET} was recorded (issue 30): policies cannot train "
                   "on it (CMP pre-training can); regenerate it with `tacsim generate` into a new --out (in this "
                   "folder its old shards count as done)")
    lossy = lossy_camera_shards(manifests)
    if lossy:
        keys = ", ".join(sorted({k for ks in lossy.values() for k in ks}))
        shards = sorted(lossy)
        where = "meta/info.json" if len(shards) == sum(1 for m in manifests if m.get("frames")) else (
            f"{layout.manifest_path(shards[0])}: shard(s) {shards[:5]}{' ...' if len(shards) > 5 else ''} "
            f"({len(shards)} of {len(manifests)})")
        out.append(f"{where}: camera video stored lossy ({keys}: H.264 yuv420p, made before issue 30): what a "
                   "policy or CMP trains on differs from the renders it is evaluated on (~1.5 DN mean, tens of DN "
                   "at edges); regenerate it with `tacsim generate` into a new --out for lossless camera video")
    return out
