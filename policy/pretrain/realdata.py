"""Import real recordings (wrist camera, GelSight Mini, robot state) into the dataset layout the CMP reads.

Real data in the LeRobot v3 layout needs no import: `tacsim train cmp --data DIR` reads it directly,
provided it has `observation.images.<view>`, `observation.tactile.image` and `observation.state`
(or `observation.previous_action`). Otherwise use the plain folder format:

    SRC/
      episode_000/                 any folder name; episodes are taken in sorted order
        wrist/000000.png ...       one folder per camera view (wrist, and optionally base, side)
        gelsight/000000.png ...    raw GelSight Mini frames (240x320 or any 3:4 frame), RGB
        states.npy | states.csv    (T, 7): xyz, rotation vector, gripper
        actions.npy | actions.csv  optional (T, 7); without it the previous action is state_t - state_{t-1}
        meta.json                  optional: {"task": "insert the plug", "fps": 15}

Frames are stored as recorded (the GelSight stream losslessly); normalisation (resize to 128x160,
background subtraction against the episode's first frames, which must show the gel untouched) happens
at training time in `policy.pretrain.data`, identically for sim and real. Every mismatch (missing stream,
frame counts that differ, frames of changing size, state width, tactile aspect) is refused with a
RealDataError that names the episode and the stream.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from randomization.dataset import layout
from randomization.dataset.writer import EpisodeRecord, finalize, write_shard

VIEWS = ("wrist", "base", "side")
IMAGE_EXT = (".png", ".jpg", ".jpeg")


class RealDataError(ValueError):
    """The plain folder does not follow the documented format."""


def _images(folder: Path) -> np.ndarray:
    from PIL import Image

    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_EXT)
    if not files:
        raise RealDataError(f"{folder} holds no .png/.jpg frames")
    arrs = [np.asarray(Image.open(p).convert("RGB")) for p in files]
    shapes = {a.shape for a in arrs}
    if len(shapes) > 1:
        raise RealDataError(f"{folder}: frames change size within the episode ({sorted(shapes)})")
    return np.stack(arrs)


def _table(folder: Path, name: str) -> np.ndarray | None:
    if (folder / f"{name}.npy").is_file():
        return np.load(folder / f"{name}.npy").astype(np.float32)
    if (folder / f"{name}.csv").is_file():
        return np.loadtxt(folder / f"{name}.csv", delimiter=",", ndmin=2).astype(np.float32)
    return None


def import_plain_folder(src: str | Path, out: str | Path, state_dim: int = 7, fps: float | None = None,
                        tactile_aspect: float | None = 0.75) -> dict:
    """Convert a plain folder of real recordings into a dataset; returns meta/info.json's content.

    Args:
        tactile_aspect: required H / W of the GelSight frames (0.75: the GelSight Mini's 240x320, the
            same as tacsim's sensor), None to accept any.
    Raises:
        RealDataError: on any mismatch, naming the episode and the stream; a missing `src`.
        ValueError: `out` is not a new or empty folder (assets.outputs.check_out_dir).
    """
    from assets.outputs import check_out_dir
    src, out = Path(src), Path(out)
    if not src.is_dir():
        raise RealDataError(f"{src}: {'is a file, not a folder' if src.exists() else 'no such folder'} (the recordings "
                            "to import: one folder per episode, see policy/pretrain/realdata.py)")
    # Before anything is read: import writes a new dataset, never into one (or any folder) that exists.
    check_out_dir(out, writer="this import did not write (it writes a new dataset)")
    if out.resolve() == src.resolve() or src.resolve() in out.resolve().parents:
        raise RealDataError(f"--out {out} is inside the recordings {src}; name a folder outside it")
    eps = sorted(p for p in src.iterdir() if p.is_dir())
    if not eps:
        raise RealDataError(f"{src} holds no episode folders (see policy/pretrain/realdata.py for the format)")
    records, shapes, views0 = [], {}, None
    task_names: dict[str, int] = {}
    for k, ep in enumerate(eps):
        views = tuple(v for v in VIEWS if (ep / v).is_dir())
        if not views:
            raise RealDataError(f"{ep.name}: no camera folder (expected one of {', '.join(VIEWS)})")
        if views0 is None:
            views0 = views
        elif views != views0:
            raise RealDataError(f"{ep.name}: camera views {views} differ from the first episode's {views0}")
        if not (ep / "gelsight").is_dir():
            raise RealDataError(f"{ep.name}: no gelsight/ folder of GelSight frames")
        streams = {f"observation.images.{v}": _images(ep / v) for v in views}
        streams["observation.tactile.image"] = _images(ep / "gelsight")
        states = _table(ep, "states")
        if states is None:
            raise RealDataError(f"{ep.name}: no states.npy or states.csv")
        if states.ndim != 2 or states.shape[1] != state_dim:
            raise RealDataError(f"{ep.name}: states have shape {states.shape}, expected (T, {state_dim})")
        lengths = {key: len(v) for key, v in streams.items()} | {"states": len(states)}
        actions = _table(ep, "actions")
        if actions is not None:
            if actions.shape != states.shape:
                raise RealDataError(f"{ep.name}: actions have shape {actions.shape}, states {states.shape}")
            lengths["actions"] = len(actions)
        if len(set(lengths.values())) > 1:
            raise RealDataError(f"{ep.name}: streams have different frame counts {lengths}; "
                                "every stream needs one entry per frame")
        th, tw = streams["observation.tactile.image"].shape[1:3]
        if tactile_aspect is not None and abs(th / tw - tactile_aspect) > 0.02:
            raise RealDataError(f"{ep.name}: GelSight frames are {th}x{tw} (HxW, aspect {th / tw:.3f}); expected "
                                f"aspect {tactile_aspect} (240x320, landscape); rotate or crop them")
        for key, v in streams.items():
            if key in shapes and shapes[key] != v.shape[1:]:
                raise RealDataError(f"{ep.name}: {key} frames are {v.shape[1:]}, earlier episodes {shapes[key]}")
            shapes[key] = v.shape[1:]
        meta = json.loads((ep / "meta.json").read_text()) if (ep / "meta.json").is_file() else {}
        fps = fps or meta.get("fps") or 15.0
        task = meta.get("task", "real recording")
        ti = task_names.setdefault(task, len(task_names))
        prev = (np.concatenate([np.zeros((1, state_dim), np.float32), actions[:-1]]) if actions is not None
                else np.diff(states, axis=0, prepend=states[:1]))
        frames = {**streams, "observation.state": states, "observation.previous_action": prev.astype(np.float32)}
        if actions is not None:
            frames["action"] = actions
        records.append(EpisodeRecord(k, ti, task, frames, {"source": str(ep), "success": True}))
    feats = [layout.Feature("observation.state", "float32", (state_dim,)),
             layout.Feature("observation.previous_action", "float32", (state_dim,))]
    if all("action" in r.frames for r in records):
        feats.append(layout.Feature("action", "float32", (state_dim,)))
    feats += [layout.Feature(key, "video", tuple(shape)) for key, shape in shapes.items()]
    for r in records:
        r.frames = {f.key: r.frames[f.key] for f in feats}
    write_shard(out, 0, records, feats, float(fps), {"imported_from": str(src)})
    return finalize(out, {"source": "real (plain folder import)"})
