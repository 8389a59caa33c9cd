"""tacsim's side of scripts/check_lerobot.sh: what tacsim's own reader returns, for the client to match.

    tacsim_reference.py DATASET OUT   writes OUT.npz (frames at a few indices, action chunks) and OUT.json

Runs in tacsim's venv; load_with_lerobot.py runs in LeRobot's and compares.
"""

import json
import sys
from pathlib import Path

import numpy as np

from randomization.dataset.reader import ActionChunkDataset, DatasetReader

HORIZON = 4


def main(root: str, out: str) -> None:
    r = DatasetReader(root)
    chunks = ActionChunkDataset(root, horizon=HORIZON)
    n = len(r)
    ep = r._cols["episode_index"]
    ends = [int(np.flatnonzero(ep == e)[-1]) for e in np.unique(ep)]
    picks = sorted({0, 1, ends[0] - 1, ends[0], min(ends[0] + 1, n - 1), n - 1})
    arrays, tasks = {}, {}
    for i in picks:
        f = r.frame(i)
        for k in (*r.numeric_keys, *r.video_keys, "task_index", "episode_index", "frame_index", "timestamp"):
            arrays[f"{i}/{k}"] = np.asarray(f[k])
        c = chunks[i]
        arrays[f"{i}/action_chunk"] = c["action"]
        arrays[f"{i}/action_is_pad"] = c["action_is_pad"]
        tasks[i] = r.episodes[int(f["episode_index"])]["tasks"][0]
    np.savez_compressed(out + ".npz", **arrays)
    meta = {"frames": n, "episodes": len(r.episodes), "fps": r.fps, "picks": picks, "tasks": tasks,
            "horizon": HORIZON, "numeric_keys": r.numeric_keys, "video_keys": r.video_keys,
            "shapes": {k: v["shape"] for k, v in r.features.items()}}
    Path(out + ".json").write_text(json.dumps(meta))
    print(f"ok tacsim reader: {n} frames, {len(r.episodes)} episodes at {r.fps} fps; reference frames {picks}")


if __name__ == "__main__":
    main(*sys.argv[1:3])
