"""`tacsim dataset upgrade DIR`: rewrite an older tacsim dataset's metadata in the current format, in place.

Format 1 (tacsim before 2026-12-15) did not load in LeRobot: its markers were declared (N, 2) but stored as
flat rows, video features had no axis names, stats.json had no video entries, tasks.parquet had no
pandas index. All of that is metadata: the upgrade declares the markers flat (as the rows already are),
names the video axes, computes the videos' per-channel stats by decoding them, and rewrites
tasks.parquet and info.json. Frame data (data/, videos/, meta/episodes/) is never written: it is checked
against the manifests' sha256 before and after.

Each file is written beside its final name and renamed over it (``write_json_atomic``); meta/info.json,
which carries the format marker, goes last, so an interrupted upgrade leaves a dataset that still reads
as the old format and the same command finishes it.
"""

from __future__ import annotations

import json
from pathlib import Path

from randomization.dataset import layout
from randomization.dataset.manifest import verify_files
from randomization.dataset.writer import finalize, list_manifests


def upgrade(root: str | Path) -> dict:
    """Upgrade the dataset at `root` to ``layout.TACSIM_FORMAT``; a current one is left as it is.

    Returns {"dir", "from_format", "to_format", "upgraded"}.
    Raises:
        FileNotFoundError: `root` is not a folder with meta/info.json.
        ValueError: a folder tacsim did not write, a damaged or unfinished dataset (with the fix).
    """
    root = Path(root)
    info_path = root / "meta" / "info.json"
    if not info_path.is_file():
        if (root / "meta" / "manifests").is_dir():
            raise ValueError(f"{root} is an unfinished generate run (shard manifests, no meta/info.json): run the same "
                             "generate command to finish it; today's tacsim finishes it in the current format")
        raise FileNotFoundError(f"{root} is not a dataset (no meta/info.json); upgrade rewrites tacsim datasets only")
    try:
        info = json.loads(info_path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{root}/meta/info.json is not valid JSON ({exc}); regenerate the dataset") from None
    problems: list[str] = []
    manifests = list_manifests(root, problems)
    if info.get("robot_type") != layout.ROBOT_TYPE or not manifests:
        raise ValueError(f"{root} was not written by tacsim (robot_type {info.get('robot_type')!r}, "
                         f"{len(manifests)} shard manifests); upgrade rewrites only tacsim datasets' metadata")
    before = int(info.get("tacsim_format", 1))
    if before > layout.TACSIM_FORMAT:
        raise ValueError(f"{root} is in tacsim dataset format {before}, newer than this tacsim's "
                         f"{layout.TACSIM_FORMAT}; update tacsim")
    if before == layout.TACSIM_FORMAT:
        return {"dir": str(root), "from_format": before, "to_format": before, "upgraded": False}
    for m in manifests:
        problems += verify_files(root, m["files"])
    if problems:
        raise ValueError(f"{root} is damaged ({problems[0]}); `tacsim dataset validate {root}` lists every problem: "
                         "regenerate it (same generate command) before upgrading")
    # The same derivation as a finished generate run, refusing to renumber frame rows.
    keep = {k: v for k, v in info.items() if k not in _DERIVED}
    finalize(root, keep, frames_untouched=True)
    after = [p for m in list_manifests(root) for p in verify_files(root, [f for f in m["files"]])]
    if after:  # cannot happen: finalize(frames_untouched=True) writes no frame file
        raise RuntimeError(f"{root}: frame files changed during the upgrade ({after[0]})")
    return {"dir": str(root), "from_format": before, "to_format": layout.TACSIM_FORMAT, "upgraded": True}


# info.json fields that finalize derives; everything else (the generate command, merged_from, source) is kept.
_DERIVED = {"codebase_version", "tacsim_format", "robot_type", "fps", "total_episodes", "total_frames", "total_tasks",
            "chunks_size", "data_files_size_in_mb", "video_files_size_in_mb", "data_path", "video_path", "splits",
            "features", "total_shards", "shards"}
