"""LeRobot's side of scripts/check_lerobot.sh: load a tacsim dataset with LeRobotDataset and compare.

    load_with_lerobot.py DATASET REF     (REF.npz / REF.json from tacsim_reference.py)

Runs in LeRobot's virtualenv, offline, from the local root; imports nothing of tacsim. Each check prints
one `ok ...` line; the first failing one raises with what differs.
"""

import json
import sys

import numpy as np
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.utils.feature_utils import dataset_to_policy_features
from lerobot.utils.import_utils import get_safe_default_video_backend

INDEX = ("timestamp", "frame_index", "episode_index", "index", "task_index")


def check(cond, what):
    if not cond:
        raise SystemExit(f"FAILED: {what}")


def main(root: str, ref_path: str) -> None:
    ref = json.loads(open(ref_path + ".json").read())
    arrays = np.load(ref_path + ".npz")
    fps = ref["fps"]
    backend = get_safe_default_video_backend()
    print(f"LeRobot's default video backend here: {backend}")
    ds = LeRobotDataset("tacsim/check", root=root, video_backend="pyav", return_uint8=True,
                        delta_timestamps={"action": [k / fps for k in range(ref["horizon"])]})
    check(ds.num_frames == ref["frames"] and ds.num_episodes == ref["episodes"],
          f"{ds.num_frames} frames / {ds.num_episodes} episodes, tacsim has {ref['frames']} / {ref['episodes']}")
    check(isinstance(ds.fps, int) and ds.fps == fps, f"fps {ds.fps!r}, tacsim {fps}")
    print(f"ok LeRobotDataset: {ds.num_frames} frames, {ds.num_episodes} episodes, fps {ds.fps}, "
          f"{len(ds.meta.tasks)} task(s): {list(ds.meta.tasks.index)}")
    feats = {k: v for k, v in ds.meta.features.items() if k not in INDEX}
    check(set(feats) == set(ref["numeric_keys"]) | set(ref["video_keys"]), f"features {sorted(feats)}")
    # Stats: every feature, in its shape; videos per channel (3, 1, 1) in [0, 1].
    for k, f in feats.items():
        st = ds.meta.stats.get(k)
        check(st is not None, f"no stats for {k}")
        want = (3, 1, 1) if f["dtype"] == "video" else tuple(f["shape"])
        for s in ("min", "max", "mean", "std"):
            check(tuple(np.asarray(st[s]).shape) == want, f"stats[{k}][{s}] shape {np.asarray(st[s]).shape} != {want}")
        if f["dtype"] == "video":
            check(0 <= np.min(st["min"]) and np.max(st["max"]) <= 1, f"stats[{k}] outside [0, 1]")
    print(f"ok stats: {len(feats)} features, each in its shape (videos 3x1x1 in [0, 1])")
    pf = dataset_to_policy_features(ds.meta.features)
    print("ok policy features: " + ", ".join(f"{k} {v.type.name} {tuple(v.shape)}" for k, v in sorted(pf.items())))
    worst = {}
    for i in ref["picks"]:
        item = ds[i]
        check(item["task"] == ref["tasks"][str(i)], f"frame {i}: task {item['task']!r}, tacsim {ref['tasks'][str(i)]!r}")
        for k in ("episode_index", "frame_index", "task_index"):
            check(int(item[k]) == int(arrays[f"{i}/{k}"]), f"frame {i}: {k} {int(item[k])} != {int(arrays[f'{i}/{k}'])}")
        check(abs(float(item["timestamp"]) - float(arrays[f"{i}/timestamp"])) < 1e-6, f"frame {i}: timestamp")
        for k in ref["numeric_keys"]:
            got, want = item[k].numpy(), arrays[f"{i}/{k}"]
            if k == "action":  # a chunk: delta_timestamps
                want = arrays[f"{i}/action_chunk"]
                check(np.array_equal(item["action_is_pad"].numpy(), arrays[f"{i}/action_is_pad"]),
                      f"frame {i}: action_is_pad {item['action_is_pad'].tolist()}")
            check(got.size == want.size and np.allclose(got.reshape(want.shape), want),
                  f"frame {i}: {k} differs ({got.shape} vs {want.shape})")
        for k in ref["video_keys"]:
            got = item[k]
            check(got.dtype == torch.uint8 and tuple(got.shape) == tuple(np.moveaxis(arrays[f"{i}/{k}"], -1, 0).shape),
                  f"frame {i}: {k} is {got.dtype} {tuple(got.shape)}")
            d = np.abs(got.permute(1, 2, 0).numpy().astype(int) - arrays[f"{i}/{k}"].astype(int)).max()
            worst[k] = max(worst.get(k, 0), int(d))
    print(f"ok {len(ref['picks'])} frames {ref['picks']}: task strings, index columns, numeric features and "
          f"{ref['horizon']}-step action chunks (padding included) equal tacsim's reader")
    for k, d in worst.items():
        check(d == 0, f"{k}: decoded frames differ from tacsim's reader by up to {d}")
    print("ok decoded video frames identical to tacsim's reader: " + ", ".join(worst))
    batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=2, shuffle=False, num_workers=0)))
    print("ok DataLoader batch: " + ", ".join(f"{k} {tuple(v.shape)}" for k, v in batch.items()
                                               if hasattr(v, "shape") and k not in INDEX))


if __name__ == "__main__":
    main(*sys.argv[1:3])
